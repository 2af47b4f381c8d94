//! `swarm certs`: the certificates of a deployment's mutual TLS: a CA and,
//! per host of the manifest, a key and a certificate signed by it.

use std::fs::OpenOptions;
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use rcgen::{
    BasicConstraints, Certificate, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose, SanType,
};
use swarm_runtime::deployment::{Deployment, HostConfig};

use crate::failure::Failure;

/// Arguments of `swarm certs`.
#[derive(Args)]
pub struct CertsArgs {
    /// The deployment manifest whose hosts get certificates.
    #[arg(long, value_name = "FILE")]
    deployment: PathBuf,
    /// Where to write ca.pem, ca.key and <host>.pem, <host>.key per host.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Replace files that exist already (otherwise nothing is written).
    #[arg(long)]
    force: bool,
}

/// The PEM files of one deployment's credentials.
struct Credentials {
    /// (file name, contents, whether it is a private key) in writing order.
    files: Vec<(String, String, bool)>,
}

/// Makes the CA and one key and certificate per host: common name the
/// host's name, subject alternative names its manifest address and name.
fn make(deployment: &Deployment) -> Result<Credentials, Failure> {
    let mut ca_params = CertificateParams::default();
    ca_params.distinguished_name.push(DnType::CommonName, "swarm-hddm deployment CA");
    ca_params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca_params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let ca_key = KeyPair::generate().context("generating the CA key")?;
    let ca_cert = ca_params.self_signed(&ca_key).context("signing the CA certificate")?;
    let mut files = vec![
        ("ca.pem".to_owned(), ca_cert.pem(), false),
        ("ca.key".to_owned(), ca_key.serialize_pem(), true),
    ];
    let issuer = Issuer::new(ca_params, ca_key);
    for h in &deployment.hosts {
        let (cert, key) = host_certificate(h, &issuer)?;
        files.push((format!("{}.pem", h.name), cert.pem(), false));
        files.push((format!("{}.key", h.name), key.serialize_pem(), true));
    }
    Ok(Credentials { files })
}

/// One host's certificate and key (PEM), signed by `issuer`.
fn host_certificate(
    h: &HostConfig,
    issuer: &Issuer<'_, KeyPair>,
) -> Result<(Certificate, KeyPair), Failure> {
    let ip = h.address;
    let mut params = CertificateParams::default();
    params.distinguished_name.push(DnType::CommonName, h.name.as_str());
    params.subject_alt_names = vec![
        SanType::IpAddress(ip.into()),
        SanType::DnsName(h.name.as_str().try_into().context("host name as a DNS name")?),
    ];
    params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    params.extended_key_usages =
        vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth];
    let key = KeyPair::generate().context("generating a host key")?;
    let cert = params.signed_by(&key, issuer).context("signing a host certificate")?;
    Ok((cert, key))
}

/// Writes every file into `dir`; refuses if one exists, unless `force`.
fn write_all(dir: &Path, creds: &Credentials, force: bool) -> Result<(), Failure> {
    let existing = creds.files.iter().find(|(n, _, _)| dir.join(n).exists());
    if let (false, Some((name, _, _))) = (force, existing) {
        return Err(Failure::usage(format_args!(
            "{} exists: pass --force to replace the deployment's certificates",
            dir.join(name).display()
        )));
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (name, text, secret) in &creds.files {
        let path = dir.join(name);
        if force && path.exists() {
            std::fs::remove_file(&path).with_context(|| format!("replacing {}", path.display()))?;
        }
        let mode = if *secret { 0o600 } else { 0o644 };
        let mut f = OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(mode)
            .open(&path)
            .with_context(|| format!("creating {}", path.display()))?;
        f.write_all(text.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// Makes and writes the deployment's certificates.
pub fn run(args: CertsArgs) -> Result<(), Failure> {
    let deployment = Deployment::load_hosts(&args.deployment)?;
    let creds = make(&deployment)?;
    write_all(&args.out, &creds, args.force)?;
    eprintln!(
        "certs: CA and {} host certificates in {} (keep ca.key offline; each host needs only \
         ca.pem and its own .pem and .key)",
        deployment.hosts.len(),
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::os::unix::fs::PermissionsExt;

    use super::*;

    fn manifest(dir: &Path) -> PathBuf {
        let p = dir.join("hosts.toml");
        std::fs::write(
            &p,
            "[[hosts]]\nname = \"hostA\"\naddress = \"10.213.77.1\"\nrobots = [1]\n\
             zenoh = { mode = \"client\", connect = [\"tcp/10.213.77.3:7447\"] }\n\
             [[hosts]]\nname = \"hostC\"\naddress = \"10.213.77.3\"\nstation = true\n\
             operator = true\nzenoh = { mode = \"router\", listen = [\"tcp/10.213.77.3:7447\"] }\n",
        )
        .unwrap();
        p
    }

    fn args(dir: &Path, force: bool) -> CertsArgs {
        CertsArgs { deployment: manifest(dir), out: dir.join("certs"), force }
    }

    #[test]
    fn makes_a_ca_and_one_certificate_per_host_with_private_keys() {
        let dir = tempfile::tempdir().unwrap();
        run(args(dir.path(), false)).unwrap();
        let out = dir.path().join("certs");
        for (name, mode) in [
            ("ca.pem", 0o644),
            ("ca.key", 0o600),
            ("hostA.pem", 0o644),
            ("hostA.key", 0o600),
            ("hostC.pem", 0o644),
            ("hostC.key", 0o600),
        ] {
            let meta = std::fs::metadata(out.join(name)).unwrap();
            assert_eq!(meta.permissions().mode() & 0o777, mode, "{name}");
        }
        for key in ["ca.key", "hostA.key"] {
            KeyPair::from_pem(&std::fs::read_to_string(out.join(key)).unwrap()).unwrap();
        }
        assert!(std::fs::read_to_string(out.join("ca.pem")).unwrap().contains("BEGIN CERTIFICATE"));
    }

    #[test]
    fn a_host_certificate_names_the_host_and_its_address() {
        let dir = tempfile::tempdir().unwrap();
        let d = Deployment::load_hosts(&manifest(dir.path())).unwrap();
        let ca_key = KeyPair::generate().unwrap();
        let issuer = Issuer::new(CertificateParams::default(), ca_key);
        let (cert, _) = host_certificate(&d.hosts[0], &issuer).unwrap();
        let der = cert.der().to_vec();
        let has = |needle: &[u8]| der.windows(needle.len()).any(|w| w == needle);
        // The common name (UTF8String "hostA") and the IP SAN (context tag 7, 4 bytes).
        assert!(has(&[0x0c, 5, b'h', b'o', b's', b't', b'A']), "common name");
        assert!(has(&[0x87, 4, 10, 213, 77, 1]), "IP subject alternative name");
    }

    #[test]
    fn refuses_to_overwrite_without_force() {
        let dir = tempfile::tempdir().unwrap();
        run(args(dir.path(), false)).unwrap();
        let before = std::fs::read(dir.path().join("certs/hostA.key")).unwrap();
        let e = run(args(dir.path(), false)).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.message().contains("--force"), "{}", e.message());
        assert_eq!(std::fs::read(dir.path().join("certs/hostA.key")).unwrap(), before);
        run(args(dir.path(), true)).unwrap();
        let after = std::fs::read(dir.path().join("certs/hostA.key")).unwrap();
        assert_ne!(after, before, "--force makes new keys");
        let meta = std::fs::metadata(dir.path().join("certs/hostA.key")).unwrap();
        assert_eq!(meta.permissions().mode() & 0o777, 0o600);
    }

    #[test]
    fn an_address_that_is_no_ipv4_address_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let a = args(dir.path(), false);
        let text = std::fs::read_to_string(&a.deployment).unwrap();
        std::fs::write(&a.deployment, text.replace("\"10.213.77.1\"", "\"hostA.lan\"")).unwrap();
        let e = run(a).unwrap_err();
        let message = e.message();
        assert!(message.contains("hosts[0].address") && message.contains("IPv4"), "{message}");
        assert!(!dir.path().join("certs").exists(), "nothing written");
    }
}
