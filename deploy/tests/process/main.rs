//! Process tests: each drives the `swarm` binary that cargo built for this
//! run (`CARGO_BIN_EXE_swarm`). One test binary with a module per area, so
//! the binary's dependencies are linked once.

mod alerts;
mod bad_input;
mod bench;
mod chaos;
mod cli;
mod common;
mod console_browser;
mod console_http;
mod eval;
mod forged;
mod live;
mod multihost;
mod record;
mod replay;
mod scenarios;
mod systemd;
mod tls;
mod up;
