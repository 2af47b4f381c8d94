//! A manifest grown to more robots: the same hosts, shards and links, each
//! robot of the template standing for a block of robots.
//!
//! `swarm bench scale --deployment` runs swarms of many sizes on one set of
//! hosts; writing a manifest per size by hand would let the placement drift
//! between sizes. [`Deployment::scaled`] keeps it fixed: robot `t` of a
//! template with `T` robots becomes the block
//! `(t-1)·n/T + 1 ..= t·n/T` (integer division) of a swarm of `n`, and
//! every host and shard that held `t` holds its block. So each host and
//! shard keeps its share of the swarm (to within one robot), a shard's
//! robots stay on the hosts they were on, and a standby stands by for the
//! same shard.
//!
//! What it guarantees: the result is a manifest [`Deployment::load`]
//! accepts for a scenario of `n` robots whenever the template is valid for
//! its own `T` and `n >= T` (checked: a smaller `n` would leave a host or
//! shard without its robots); relative certificate paths are made absolute,
//! so the result may be written anywhere.
//!
//! ```
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use swarm_runtime::deployment::Deployment;
//! let dir = tempfile::tempdir()?;
//! let template = dir.path().join("demo.toml");
//! std::fs::write(&template, r#"
//! [[hosts]]
//! name = "hostA"
//! address = "10.0.0.1"
//! robots = [1, 2]
//! zenoh = { mode = "client", connect = ["tcp/10.0.0.3:7447"] }
//! [[hosts]]
//! name = "hostC"
//! address = "10.0.0.3"
//! robots = [3]
//! station = true
//! operator = true
//! zenoh = { mode = "router", listen = ["tcp/10.0.0.3:7447"] }
//! "#)?;
//! let scaled = dir.path().join("demo-9.toml");
//! std::fs::write(&scaled, Deployment::scaled(&template, 9)?)?;
//! let d = Deployment::load(&scaled, 9)?;
//! assert_eq!(d.hosts[0].robots, (1..=6).collect::<Vec<u32>>());
//! assert_eq!(d.hosts[1].robots, [7, 8, 9]);
//! # Ok(()) }
//! ```

use std::path::Path;

use super::{Deployment, DeploymentError};

impl Deployment {
    /// The manifest at `template` grown to `n` robots (see the module
    /// docs), as TOML.
    pub fn scaled(template: &Path, n: usize) -> Result<String, DeploymentError> {
        let err = |field: &str, message: String| DeploymentError {
            file: template.to_path_buf(),
            field: field.to_string(),
            message,
        };
        let loaded = Self::load_hosts(template)?;
        let robots_of_template = loaded.hosts.iter().map(|h| h.robots.len()).sum::<usize>();
        if n < robots_of_template {
            return Err(err(
                "hosts",
                format!(
                    "the template places {robots_of_template} robots; it grows to {robots_of_template} or more, not {n}"
                ),
            ));
        }
        // The template as written (no resolved shards), paths made absolute.
        let text = std::fs::read_to_string(template)
            .map_err(|e| err("", format!("cannot read the file: {e}")))?;
        let mut d: Self = crate::toml_file::from_toml(&text).map_err(|(f, m)| err(&f, m))?;
        d.resolve_paths(template.parent().unwrap_or(Path::new(".")));
        let block = |t: u32| {
            let (t, big_t, n) = (t as usize, robots_of_template, n);
            ((t - 1) * n / big_t + 1)..=(t * n / big_t)
        };
        let grow = |ids: &mut Vec<u32>| {
            *ids = ids.iter().flat_map(|&t| block(t)).map(|r| r as u32).collect();
        };
        d.hosts.iter_mut().for_each(|h| grow(&mut h.robots));
        d.shards.iter_mut().for_each(|s| grow(&mut s.robots));
        d.description =
            format!("{} (grown from {robots_of_template} to {n} robots)", d.description);
        toml::to_string(&d).map_err(|e| err("", format!("cannot write the grown manifest: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deployment::shards::tests::SHARDED;

    fn grown(template: &str, n: usize) -> Result<Deployment, DeploymentError> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.toml");
        std::fs::write(&path, template).unwrap();
        let out = dir.path().join("grown.toml");
        std::fs::write(&out, Deployment::scaled(&path, n)?).unwrap();
        Ok(Deployment::load(&out, n).expect("a grown manifest loads"))
    }

    #[test]
    fn hosts_and_shards_keep_their_share_and_their_standby() {
        let d = grown(SHARDED, 1024).unwrap();
        let range = |a: u32, b: u32| (a..=b).collect::<Vec<u32>>();
        assert_eq!(d.hosts[0].robots, range(1, 682));
        assert_eq!(d.hosts[1].robots, range(683, 1024));
        assert!(d.hosts[2].robots.is_empty());
        let (west, east) = (&d.shards()[0], &d.shards()[1]);
        assert_eq!((west.robots.clone(), west.host.as_str()), (range(1, 682), "hostA"));
        assert_eq!((east.robots.clone(), east.host.as_str()), (range(683, 1024), "hostC"));
        assert_eq!(d.standby_of(west).map(|s| s.name.as_str()), Some("east"));
    }

    #[test]
    fn every_size_from_the_templates_own_is_valid() {
        for n in 3..=40 {
            let d = grown(SHARDED, n).unwrap();
            let placed: usize = d.hosts.iter().map(|h| h.robots.len()).sum();
            assert_eq!(placed, n);
        }
    }

    #[test]
    fn fewer_robots_than_the_template_places_are_refused() {
        let e = grown(SHARDED, 2).unwrap_err();
        assert!(e.message.contains("places 3 robots"), "{e}");
    }

    #[test]
    fn relative_certificate_paths_become_absolute() {
        let template = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/hosts/demo-mtls.toml");
        let text = Deployment::scaled(&template, 6).unwrap();
        let ca = template.parent().unwrap().join("certs/ca.pem");
        assert!(text.contains(&ca.display().to_string()), "{text}");
    }
}
