//! The `swarm` subcommands: one module per subcommand, each holding its clap
//! arguments and its `run(args) -> Result<(), Failure>`, plus [`args`] for
//! what several of them share. The submodules never use this module, so the
//! only way between them is through `args` and the crate's `failure`.

pub mod agent;
pub mod args;
pub mod bench;
pub mod bridge;
pub mod certs;
pub mod clean;
pub mod console;
pub mod eval;
pub mod inspect;
pub mod merge;
pub mod operator;
pub mod record;
pub mod replay;
pub mod sim;
pub mod station;
pub mod status;
pub mod systemd;
pub mod threshold;
pub mod topic;
pub mod up;

use clap::Subcommand;

/// The subcommands of `swarm`.
#[derive(Subcommand)]
pub enum Command {
    /// Run a scenario in one deterministic process (all robots, station and operator in lockstep).
    #[command(long_about = "Run a scenario in one process, every robot, the station and the \
        scripted operator stepping in lockstep. Deterministic for a seed: the oracle for \
        multi-process runs.\n\nWrites DIR.partial/ while running and renames it to DIR when \
        done: summary.json, trajectory.csv, events.csv, run.mcap (every topic, sim time as \
        log time; --no-record: none) and the plots trajectories.png, \
        obstacle_distances.png, decision_info.png, intervention.png.\n\n\
        Example: swarm sim deploy/scenarios/paper.toml --out runs/paper --trigger baseline")]
    Sim(sim::SimArgs),
    /// Compute the Bayes-risk-optimal HDDM threshold (eq. 14-17).
    #[command(long_about = "Compute the HDDM threshold that minimises the Bayes risk \
        B = c1 DT + c2 ER of a drift-diffusion model with drift V (the initial velocity error \
        v~0), noise S and start point P (the initial position error p~0). With P > 0 the \
        wanted threshold is B's interior local minimum; if B has none the command says so \
        and exits with 1.\n\nExample (the paper scenario's 3.00 m): \
        swarm threshold --drift 1 --sigma 1.2 --c1 1 --c2 60 --p0 0.1")]
    Threshold(threshold::ThresholdArgs),
    /// Run a scenario as a multi-process deployment on this host (station, operator, one process per robot).
    #[command(long_about = "Run a scenario as separate processes on this host: one station, one \
        operator and one agent per robot, all started from this binary and sharing state \
        zero-copy through iceoryx2 shared memory. Runs to the scenario's horizon in real time \
        (--speed 10: ten times faster), stops and reaps every process, and writes the same run \
        folder as `swarm sim` (mode \"up\") plus process ids, latencies and each process's log \
        in DIR/logs/, and the recording of every topic in DIR/run.mcap (a `swarm record` \
        process; --no-record: none; --live IP:PORT also serves it to the Foxglove app). Ctrl-C stops everything and leaves no process and no shared memory behind.\n\n\
        Example: swarm up deploy/scenarios/paper.toml --out runs/paper-up --speed 10\n\
        Watch it from another terminal: swarm topic list --domain default")]
    Up(up::UpArgs),
    /// One robot as its own process (normally started by `swarm up`).
    #[command(long_about = "Run robot N of a scenario as its own process: NSBC control in real \
        time, state published every step on swarm/<scenario>/robot/N/state, commands read from \
        .../robot/N/command and acknowledged on .../robot/N/ack. Keeps controlling itself when \
        the station or the operator is gone. `swarm up` starts one per robot; by hand, give every \
        process the same --domain and --start-at, and start `swarm station` and \
        `swarm operator` too.")]
    Agent(agent::AgentArgs),
    /// The data-processing station as its own process (normally started by `swarm up`).
    Station(station::StationArgs),
    /// The operator as its own process: scripted policy or a console for a person (normally started by `swarm up`).
    #[command(long_about = "Answer the station's alerts under a name of one's own. By default \
        the scenario's scripted policy answers; with --interactive a person does, at this \
        terminal: `[TARGET] accept` (the scenario's suggested task), `[TARGET] intervene X Y`, \
        `[TARGET] supervise`, `[TARGET] cancel`, `claim`, `release`, `hold`, `go`, `list`, \
        `help`. Actions are re-sent until the station replies; the station alone commands the \
        robots.")]
    Operator(operator::OperatorArgs),
    /// The web console: an operator whose answers come from people at a page it serves.
    #[command(long_about = "Serve the web console of a running deployment at --listen and answer \
        the station's alerts under --name from it: a live map (arena, obstacles and their safety \
        circles, robots with their trails and goals, human-task waypoints), each robot's \
        decision evidence Z against its threshold, the alerts with claim / release and their \
        allowed answers (click the map to pick a waypoint), hold-all and release, and the event \
        log. The page and its scripts are built in: it loads nothing from the network. \
        `swarm up --console ADDR` starts one in place of the scripted operator.\n\n\
        Example: swarm console deploy/scenarios/paper.toml --domain D --start-at NS \
        --listen 127.0.0.1:8081 --name bob")]
    Console(console::ConsoleArgs),
    /// The host bridge: carries a multi-host deployment's topics between this host's iceoryx2 and zenoh.
    #[command(long_about = "Forward the topics of a multi-host deployment between this host's \
        iceoryx2 bus and zenoh: robot states and acks leave the robot's host, commands leave the \
        operator's host, requests leave the station's host, each tagged with its origin host and \
        never sent back to it. zenoh uses only the manifest's explicit tcp endpoints, with \
        multicast scouting off. Normally started by `swarm up --deployment FILE --host NAME`; run \
        one per host.\n\nExample: swarm bridge deploy/scenarios/paper.toml --deployment \
        deploy/hosts/local.toml --host station --domain st")]
    Bridge(bridge::BridgeArgs),
    /// Merge the run folders of a sharded station's hosts into one run folder.
    #[command(long_about = "Merge the run folders of a deployment whose station runs as \
        `[[shards]]`: `swarm up --deployment FILE --host H --out DIR` on each shard's host writes \
        a run folder of that shard's robots only; this writes one run folder of every robot. \
        Its summary.json (mode \"merged\") takes each robot's entry from the shard that \
        supervised it last (the standby's for robots whose takeover its events record, with \
        `shard_lost`), sums the robot state totals over the robots, lists every shard's alerts, \
        and says per shard its host, robots, source folder and whether its run completed; \
        events.csv and trajectory.csv hold every shard's rows in time order with a `shard` \
        column; shards/<name>/ holds a copy of each shard's folder. The shards' folders are only \
        read. A shard missing or named twice, a folder that is not there, a malformed file, or \
        folders of another host, deployment or run exit with 2 before anything is written; a \
        robot no shard has results for exits with 1 after writing.\n\n\
        Example: swarm merge --deployment deploy/hosts/demo-shards.toml --out runs/merged \
        west=runs/hostA east=runs/hostC")]
    Merge(merge::MergeArgs),
    /// Make the CA and per-host certificates and keys for a deployment's mutual TLS.
    #[command(long_about = "Make the certificates of a deployment's mutual TLS: a CA \
        (DIR/ca.pem, DIR/ca.key) and per host of the manifest a key and a certificate signed by \
        the CA (DIR/<host>.pem, DIR/<host>.key). A certificate's common name is the host's name \
        (what the access-control list matches), its subject alternative name the host's manifest \
        address (which TLS checks on connect). Keys are written mode 0600; existing files are \
        never replaced without --force. Copy to each host ca.pem and its own .pem and .key, keep \
        ca.key offline, and point the manifest's [security] section at them (mode = \"mtls\").\n\n\
        Example: swarm certs --deployment deploy/hosts/demo-mtls.toml --out deploy/hosts/certs")]
    Certs(certs::CertsArgs),
    /// Record a running deployment's topics into an MCAP file.
    Record(record::RecordArgs),
    /// Re-decide a recorded run offline (--decide), or publish it again onto a bus with its recorded timing.
    #[command(
        long_about = "Read a recording (run.mcap of `swarm sim --out` or `swarm up --out`).\n\n\
        With --decide: feed the recorded robot states, as fast as they can be read, through the \
        same station code as the live station (the recorded scenario, seed and trigger) and \
        print the crossings and episodes it would raise beside the recorded requests; \
        --threshold Z, --c2 X or --trigger T change one parameter. Open loop: the recorded \
        trajectory already holds the operator's help, so crossings at or after a robot's \
        first recorded human task are marked post-intervention. A closed-loop what-if is \
        `swarm sim` with the other parameters.\n\n\
        Without --decide: publish the recorded robot states (--only all: every recorded \
        topic) onto the bus of --domain at the recorded timing (/ --speed), so `swarm \
        station`, `swarm topic echo` or a console attach as to a live run; give a station \
        the --start-at and --speed the replay prints (its --speed times the recorded pace: a \
        `swarm up --speed S` recording is already S times fast). A recording of another wire \
        version is refused.\n\n\
        Example: swarm replay runs/paper/run.mcap --decide --threshold 4"
    )]
    Replay(replay::ReplayArgs),
    /// Show what an MCAP recording holds: duration, topics, counts, rates, sizes, metadata.
    Inspect(inspect::InspectArgs),
    /// Inspect a running deployment's topics: list, echo, hz.
    #[command(subcommand)]
    Topic(topic::TopicCommand),
    /// Remove what a crashed deployment left in shared memory.
    #[command(long_about = "Remove the iceoryx2 resources (dead nodes, their services and \
        files in /dev/shm and /tmp/iceoryx2) that a crashed deployment of DOMAIN left behind. \
        Safe while nothing of that domain runs.\n\nExample: swarm clean --domain default")]
    Clean(clean::CleanArgs),
    /// Write the systemd units of one host of a deployment, restarted under its `[restart]` policy.
    #[command(long_about = "Write the systemd units of one host of a deployment manifest: its \
        bridge, the recorder and the station where the manifest puts the station, the scripted \
        operator where it puts `operator = true`, swarm-agent@.service (one instance per robot) \
        where it puts robots, and the env file they all read (/etc/swarm-hddm/env). Each unit \
        restarts as `swarm up` would: `Restart=` from the manifest's [restart] table (or \
        --restart for every role), a back-off from 0.5 s doubling to 8 s, at most \
        --max-restarts within --restart-window; an agent resumes from its checkpoint, the \
        recorder in the next split file, the station from the recording so far.\n\n\
        Example: swarm systemd --deployment deploy/hosts/demo.toml --host hostC --out units/hostC")]
    Systemd(systemd::SystemdArgs),
    /// Every process of a running deployment and every robot's last sample.
    Status(status::StatusArgs),
    /// Benchmarks against raw iceoryx2 / zenoh baselines: latency on host, over zenoh and across simulated hosts; scale; a deployment's cost.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Monte-Carlo study of the triggers on randomized variants of the paper scenario.
    #[command(long_about = "Run a study: randomized one-robot variants of the paper scenario \
        (obstacle pair spacing and placement, lateral offset, preset speed, gains, the sigma that \
        designs the threshold, wind) plus never-stuck controls (one obstacle or none). Ground \
        truth comes from each trial's no-intervention counterfactual: stuck from the first time \
        the robot is within 1 cm of where it finally rests short of its goal. Every trigger \
        (hddm, hddm-lag on the signed lag along the path, hddm-0.1 and hddm-0.5 with decision \
        noise, baseline) runs with the scripted operator and is scored on detection rate, false-alarm rate, detection delay and completion; the \
        HDDM threshold and the baseline dwell are swept for the trade-off plot; the station's \
        intervention forecast is judged along every no-intervention run ([p10, p90] coverage, \
        Brier score, with intervals resampling trials). Family two-traps adds a second obstacle \
        pair on the way from the first rescue to a farther goal (the preset re-timed after each \
        rescue) and judges each trigger's first alarm after that rescue against a second \
        no-intervention run from the rescue's waypoint. Family head-on adds a scripted second \
        robot on the opposite mission along the subject's line, meeting it inside a gap one robot \
        passes alone (or in open space, a quarter of the trials: the hard negatives), with \
        inter-robot avoidance; its trap is needing help, the no-intervention run failing or \
        arriving more than 5 s after the subject alone, from when it first falls 5 s behind it, \
        and the operator's task a sidestep back and aside out of the gap. An offline rule grid is scored on the same no-intervention runs: speed rules \
        on the reported velocity, on finite differences and on the displacement over 0.5 / 1 / 2 s \
        (speed bound x dwell), a CUSUM on the lag rate, and the HDDM's Z; each family's operating \
        point at 1 / 5 / 10 % false alarms is chosen on the even (design) trials and reported on \
        the odd (report) trials with 95 % bootstrap intervals, with the hypothesis 'the HDDM detects a trap sooner than the best \
        speed rule at 5 % false alarms'; each 5 % point then runs closed loop, the station running \
        that rule with the scripted operator, on the report trials (completion, nuisance alarms, \
        robot-time lost). Uses --jobs threads; results depend only on --seed and \
        --trials.\n\n\
        Writes DIR.partial/ and renames it to DIR: eval.json (= summary.json), sweep.json, \
        rules.json, trials.csv, delay_histograms.png, tradeoff.png, rules.png; prints the tables \
        as markdown on stdout.\n\n\
        Example: swarm eval --family local-minima --trials 1000 --seed 1 --out runs/eval\n\
        Example: swarm eval --family local-minima --quick --out /tmp/eval (40 trials, seconds)")]
    Eval(eval::EvalArgs),
}
