//! `cargo run -p swarm-runtime --example bus_clean -- DOMAIN`: runs
//! `Bus::clean` on a domain and prints the report (a stand-in for
//! `swarm clean --domain DOMAIN` until the CLI has it).

use std::io::Write;

fn main() {
    let domain = std::env::args().nth(1).unwrap_or_else(|| "default".to_owned());
    let report = swarm_runtime::bus::Bus::clean(&domain);
    let mut out = std::io::stdout();
    let _ = writeln!(out, "{domain}: {report:?}");
}
