//! `swarm console`: the web console, an operator under its own name whose
//! answers come from people at a page it serves (map, robots, each robot's
//! evidence against its threshold, the alerts with their answers, the log).

use std::net::SocketAddrV4;

use clap::Args;
use swarm_launcher::roles::operator::{Front, OperatorOptions, run_operator};
use swarm_launcher::roles::{RESEND, RunContext};
use swarm_runtime::msg::OperatorName;

use crate::cli::args::{DeployArgs, ShardsArg, die_with_launcher, parse_live, parse_operator_name};
use crate::failure::Failure;

/// Arguments of `swarm console`.
#[derive(Args)]
#[command(after_help = "Counterpart: a running deployment (`swarm up SCENARIO --domain D`, or \
`swarm up SCENARIO --console 127.0.0.1:8080`, which starts one console in place of the scripted \
operator). Join it with a console of your own, e.g.\n  \
swarm console SCENARIO --domain D --start-at NS --listen 127.0.0.1:8081 --name bob\n\
then open http://127.0.0.1:8081/ in a browser (NS: `start_ns` of the station's status: \
`swarm topic echo swarm/<scenario>/station/status --domain D --count 1`). Every console sees \
every alert and who holds it; the station accepts the first valid answer. On an address other \
than loopback every request needs the token (--token, $SWARM_CONSOLE_TOKEN, or one made and \
printed at start).")]
pub struct ConsoleArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    #[command(flatten)]
    shards: ShardsArg,
    /// Serve the page here: an explicit unicast IPv4 address and port (never a wildcard).
    #[arg(long, value_name = "IP:PORT", default_value = "127.0.0.1:8080", value_parser = parse_live)]
    listen: SocketAddrV4,
    /// This operator's name (1-32 of A-Z a-z 0-9 _ -): its action key and its claims.
    #[arg(long, default_value = swarm_runtime::deployment::DEFAULT_OPERATOR, value_parser = parse_operator_name)]
    name: OperatorName,
    /// Token every request must carry (16-128 of A-Z a-z 0-9 _ -); required off loopback,
    /// made and printed when not given there.
    #[arg(long, env = "SWARM_CONSOLE_TOKEN", hide_env_values = true, value_parser = parse_token)]
    token: Option<String>,
}

/// Serves the console until the horizon.
pub fn run(args: ConsoleArgs) -> Result<(), Failure> {
    die_with_launcher()?;
    let (scenario, start_ns) = args.deploy.load()?;
    let token = match args.token {
        Some(t) => Some(t),
        None if !args.listen.ip().is_loopback() => {
            Some(swarm_console::server::generate_token().map_err(Failure::bad_input)?)
        }
        None => None,
    };
    let opts = OperatorOptions {
        run: RunContext { domain: args.deploy.domain, start_ns, speed: args.deploy.speed },
        name: args.name,
        front: Front::Web { listen: args.listen, token: token.clone() },
        remind: std::time::Duration::from_secs(10),
        resend: RESEND,
        shards: args.shards.list(),
    };
    let url = match &token {
        Some(t) => format!("http://{}/?token={t}", args.listen),
        None => format!("http://{}/", args.listen),
    };
    eprintln!("swarm console: {} at {url}", args.name);
    run_operator(scenario, &opts)?;
    Ok(())
}

/// Parses `--token`: 16 to 128 letters, digits, `_` or `-` (it travels in
/// a URL, a header and a cookie unescaped).
pub fn parse_token(s: &str) -> Result<String, String> {
    let valid = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
    if (16..=128).contains(&s.len()) && s.chars().all(valid) {
        Ok(s.to_string())
    } else {
        Err("use 16 to 128 letters, digits, `_` or `-`".into())
    }
}
