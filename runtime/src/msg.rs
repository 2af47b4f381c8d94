//! Wire types: the messages robots, station and operator exchange.
//!
//! Every message is a fixed-size `#[repr(C)]` value without heap pointers, so
//! the same struct can live in shared memory on one host and be encoded
//! field by field across hosts. Every message carries a [`Header`]: robot id
//! (1-based), sequence number, the sim time of the sample, and the wall-clock
//! send time used for latency measurements.
//!
//! On one host the structs travel through iceoryx2 shared memory as they
//! are ([`ZeroCopySend`]); each carries a versioned iceoryx2 type name
//! (`swarm.<Type>.v1`) which iceoryx2 compares, together with size and
//! alignment, when a process opens a service, so two builds that disagree
//! about a message fail loudly instead of misreading bytes. Change a
//! message's layout or meaning => bump its version.
//!
//! Every type also derives its JSON Schema ([`JsonSchema`]): a recording
//! names each channel's schema after the type name and carries the schema
//! derived here, so a version bump changes both and a reader without our
//! code can decode every message. In human-readable formats (JSON) a
//! non-finite float is written `null` and read back as NaN (JSON has no
//! NaN); binary formats (postcard across hosts) carry the float as it is.

use iceoryx2::prelude::ZeroCopySend;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Defines a fieldless `#[repr(u8)]` wire enum: its serde (variant names,
/// or `as "snake_case"`), schema, iceoryx2 type name and the checked
/// conversion from a raw byte ([`TryFrom<u8>`], refusing a byte no variant
/// has, which a forged sample may hold; [`WireByte`] for the receive
/// check of [`Raw`]).
macro_rules! wire_enum {
    ($(#[$meta:meta])* $name:ident => $type_name:literal $(as $case:literal)? {
        $($(#[$vmeta:meta])* $variant:ident = $value:literal),* $(,)?
    }) => {
        $(#[$meta])*
        #[repr(u8)]
        #[derive(
            Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, JsonSchema,
        )]
        $(#[serde(rename_all = $case)])?
        pub enum $name {
            $($(#[$vmeta])* $variant = $value),*
        }

        impl TryFrom<u8> for $name {
            type Error = $crate::msg::UnknownVariant;

            fn try_from(value: u8) -> Result<Self, $crate::msg::UnknownVariant> {
                match value {
                    $($value => Ok(Self::$variant),)*
                    _ => Err($crate::msg::UnknownVariant { type_name: $type_name, value }),
                }
            }
        }

        impl $crate::msg::WireByte for $name {
            fn valid(byte: u8) -> bool {
                Self::try_from(byte).is_ok()
            }
        }

        // SAFETY: a fieldless `#[repr(u8)]` enum is one byte with a fixed
        // layout, holds no pointers, references or handles, and is the same
        // in every process of one build; the versioned type name makes
        // iceoryx2 refuse peers whose definition differs. (The derive
        // insists on `#[repr(C)]`, which conflicts with `#[repr(u8)]` on
        // fieldless enums, rustc E0566, so the impl is written out.)
        #[allow(unsafe_code)]
        unsafe impl ZeroCopySend for $name {
            unsafe fn type_name() -> &'static str {
                $type_name
            }
        }
    };
}

mod raw;
pub use raw::{ByteChecked, ByteField, InvalidByte, Raw, UnknownVariant, WireByte};

mod robot_set;
pub use robot_set::RobotSet;

/// Common header of every message.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema, ZeroCopySend,
)]
#[type_name("swarm.Header.v1")]
pub struct Header {
    /// Robot the message is about, 1-based.
    pub robot: u32,
    /// Per-sender sequence number, starting at 0, +1 per message.
    pub seq: u64,
    /// Sim time of the sample (s).
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub t: f64,
    /// Wall-clock send time (ns since the Unix epoch); 0 in lockstep simulation.
    pub sent_ns: u64,
}

wire_enum! {
    /// Where the human task of the robot's latest command stands; the status
    /// persists until the next command, so one lost sample loses nothing.
    HumanTaskStatus => "swarm.HumanTaskStatus.v1" {
        /// No human task has been commanded yet.
        #[default]
        Idle = 0,
        /// The human task produced this sample's velocity.
        Running = 1,
        /// The human task reached its waypoint.
        Done = 2,
        /// The human task ran out of time before reaching its waypoint.
        Aborted = 3,
        /// The human task was cancelled by the operator.
        Cancelled = 4,
    }
}

/// A robot's state, published every control step.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema, ZeroCopySend)]
#[type_name("swarm.RobotState.v3")]
pub struct RobotState {
    /// Header; `t` is the sim time at which `position` was measured.
    pub header: Header,
    /// Position (m).
    #[serde(with = "json_float::pair")]
    #[schemars(with = "[Option<f64>; 2]")]
    pub position: [f64; 2],
    /// Actual velocity during the step that starts at `header.t` (m/s).
    #[serde(with = "json_float::pair")]
    #[schemars(with = "[Option<f64>; 2]")]
    pub velocity: [f64; 2],
    /// Status of the human task of command `command_id`.
    pub human: HumanTaskStatus,
    /// Whether the robot has been within the goal tolerance at some sample.
    pub goal_reached: bool,
    /// Whether the robot holds its position on a hold-all (the e-stop),
    /// whatever its tasks say. New in v2 (absent in v1: false).
    #[serde(default)]
    pub holding: bool,
    /// Id of the human command `human` refers to; 0 if none.
    pub command_id: u64,
    /// Sim time the human task of `command_id` started (s); NaN if none.
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub human_since: f64,
}

wire_enum! {
    /// Whether a request is raised or withdrawn.
    RequestAction => "swarm.RequestAction.v2" {
        /// The station asks a person to look at this robot.
        #[default]
        Raise = 0,
        /// The robot recovered before anyone answered.
        Withdraw = 1,
        /// The station's forecast says Z is likely to reach the threshold
        /// soon (`p_within_5s` at or above the scenario's `pre_alert`
        /// level): a pre-alert about the episode to come. New in v2.
        Forecast = 2,
        /// The forecast that raised a pre-alert fell back (below half its
        /// level, or no forecast): the pre-alert is over. New in v2.
        ForecastCleared = 3,
    }
}

/// The station asks for a human decision about one robot.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema, ZeroCopySend,
)]
#[type_name("swarm.InterventionRequest.v3")]
pub struct InterventionRequest {
    /// Header; `t` is the sim time of the sample that crossed the threshold.
    pub header: Header,
    /// Episode number of this robot, 1-based.
    pub episode: u32,
    /// Raise or withdraw.
    pub action: RequestAction,
    /// Decision information Z at the crossing (m).
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub decision_info: f64,
    /// Threshold Z was compared with (m).
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub threshold: f64,
    /// The robot's position at the crossing (m).
    #[serde(with = "json_float::pair")]
    #[schemars(with = "[Option<f64>; 2]")]
    pub position: [f64; 2],
    /// For a forecast, P(Z reaches the threshold within 5 s); NaN for the
    /// other actions. New in v3.
    #[serde(with = "json_float", default = "nan")]
    #[schemars(with = "Option<f64>")]
    pub p_within_5s: f64,
}

/// What the station's decision over one robot stands at after one sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema, ZeroCopySend)]
#[type_name("swarm.DecisionState.v4")]
pub struct DecisionState {
    /// Header; `robot` the robot decided on, `seq` the station's per-robot
    /// count, `t` the sim time of the sample decided on.
    pub header: Header,
    /// Sequence number of the robot's state sample decided on.
    pub sample_seq: u64,
    /// Decision information Z after the sample (m).
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub decision_info: f64,
    /// Threshold Z is compared with (m).
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub threshold: f64,
    /// Whether the HDDM rule fires at this sample (Z reached the threshold
    /// on its way from the previous sample).
    pub hddm_firing: bool,
    /// Whether the baseline rule (slow for a dwell time) fires at this sample.
    pub baseline_firing: bool,
    /// The robot's latest episode, 1-based; 0 before the first.
    pub episode: u32,
    /// Whether that episode is still open.
    pub episode_open: bool,
    /// Sim time of the station's latest intervention forecast of the
    /// robot (renewed every 0.1 s of sim time; NaN until it has seen a
    /// second of samples, and after a completed task re-times the robot).
    /// New in v3, as the five fields after it.
    #[serde(with = "json_float", default = "nan")]
    #[schemars(with = "Option<f64>")]
    pub forecast_t: f64,
    /// P(Z reaches the threshold within 5 s of `forecast_t`).
    #[serde(with = "json_float", default = "nan")]
    #[schemars(with = "Option<f64>")]
    pub p_within_5s: f64,
    /// P(Z reaches the threshold within 10 s of `forecast_t`).
    #[serde(with = "json_float", default = "nan")]
    #[schemars(with = "Option<f64>")]
    pub p_within_10s: f64,
    /// When Z reaches the threshold, 10 % quantile (s after `forecast_t`;
    /// NaN: later than 60 s or never, no ETA).
    #[serde(with = "json_float", default = "nan")]
    #[schemars(with = "Option<f64>")]
    pub eta_p10_s: f64,
    /// The median ETA (s after `forecast_t`; NaN: no ETA).
    #[serde(with = "json_float", default = "nan")]
    #[schemars(with = "Option<f64>")]
    pub eta_p50_s: f64,
    /// The 90 % quantile of the ETA (s after `forecast_t`; NaN: no ETA).
    #[serde(with = "json_float", default = "nan")]
    #[schemars(with = "Option<f64>")]
    pub eta_p90_s: f64,
    /// How far the robot is beside its preset path, as the station sees it
    /// (m, positive to the left of the direction of travel): the part of
    /// the position error that being late does not explain, published on
    /// its own whatever the HDDM accumulates. New in v4.
    #[serde(with = "json_float", default = "nan")]
    #[schemars(with = "Option<f64>")]
    pub sideways_offset: f64,
}

/// The value of a float field an older version did not have.
fn nan() -> f64 {
    f64::NAN
}

impl Default for DecisionState {
    fn default() -> Self {
        Self {
            header: Header::default(),
            sample_seq: 0,
            decision_info: f64::NAN,
            threshold: f64::NAN,
            hddm_firing: false,
            baseline_firing: false,
            episode: 0,
            episode_open: false,
            forecast_t: f64::NAN,
            p_within_5s: f64::NAN,
            p_within_10s: f64::NAN,
            eta_p10_s: f64::NAN,
            eta_p50_s: f64::NAN,
            eta_p90_s: f64::NAN,
            sideways_offset: f64::NAN,
        }
    }
}

wire_enum! {
    /// What a human command tells a robot to do.
    CommandAction => "swarm.CommandAction.v2" {
        /// Run a human task to `waypoint` at top priority.
        #[default]
        Intervene = 0,
        /// Leave the robot to its own tasks.
        Supervise = 1,
        /// End a running human task.
        Cancel = 2,
        /// Stop and hold the current position until released, above every
        /// task (the e-stop of a hold-all). New in v2.
        Hold = 3,
        /// End a hold: the tasks drive the robot again. New in v2.
        Release = 4,
    }
}

/// A command to one robot: the station's dispatch of an accepted answer to
/// an alert, or of a hold-all / release-all.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema, ZeroCopySend,
)]
#[type_name("swarm.InterventionCommand.v4")]
pub struct InterventionCommand {
    /// Header; `robot` is the robot the command is for, `t` the sim time it was decided.
    pub header: Header,
    /// Id of the command (non-zero), unique within `incarnation`; re-sends
    /// carry the same id.
    pub command_id: u64,
    /// The incarnation of the station that issued `command_id` (its start
    /// instant, wall clock ns; 0 in lockstep simulation). A robot tells
    /// re-sends by `(incarnation, command_id)`, so a command of another
    /// incarnation (an earlier station's, or a forged one) never makes the
    /// station's own a duplicate. New in v3.
    #[serde(default)]
    pub incarnation: u64,
    /// The episode this answers.
    pub episode: u32,
    /// What to do.
    pub action: CommandAction,
    /// Human task waypoint (m), for `Intervene`.
    #[serde(with = "json_float::pair")]
    #[schemars(with = "[Option<f64>; 2]")]
    pub waypoint: [f64; 2],
    /// Human task gain Lambda_h (1/s), for `Intervene`.
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub gain: f64,
    /// The task ends within this distance (m), for `Intervene`.
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub eps: f64,
    /// Abort the task after this many seconds; 0 or less means never.
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub timeout: f64,
}

impl std::fmt::Display for InterventionCommand {
    /// One line for logs and the console, e.g. `command 3 episode 1:
    /// intervene to (14, 9) gain 1.2 eps 0.075`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (id, episode) = (self.command_id, self.episode);
        match self.action {
            CommandAction::Intervene => write!(
                f,
                "command {id} episode {episode}: intervene to ({}, {}) gain {} eps {}",
                self.waypoint[0], self.waypoint[1], self.gain, self.eps
            ),
            CommandAction::Supervise => write!(f, "command {id} episode {episode}: supervise"),
            CommandAction::Cancel => write!(f, "command {id} episode {episode}: cancel"),
            CommandAction::Hold => write!(f, "command {id}: hold position"),
            CommandAction::Release => write!(f, "command {id}: release the hold"),
        }
    }
}

wire_enum! {
    /// How a robot handled a command.
    AckOutcome => "swarm.AckOutcome.v1" {
        /// The command was applied.
        #[default]
        Applied = 0,
        /// The command id was seen before (a re-send); nothing changed.
        Duplicate = 1,
        /// The command was refused; `reason` says why.
        Rejected = 2,
    }
}

/// Capacity of [`CommandAck::reason`] in bytes.
pub const ACK_REASON_LEN: usize = 120;

/// A robot's answer to an [`InterventionCommand`], so the sender can stop
/// re-sending it (and measure the command's one-way latency).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema, ZeroCopySend)]
#[type_name("swarm.CommandAck.v2")]
pub struct CommandAck {
    /// Header; `robot` is the acknowledging robot, `t` its sim time when it handled the command.
    pub header: Header,
    /// Id of the acknowledged command.
    pub command_id: u64,
    /// The command's `header.sent_ns` (wall clock, ns), echoed back.
    pub command_sent_ns: u64,
    /// Wall-clock time (ns) the robot received the command.
    pub received_ns: u64,
    /// What the robot did with it.
    pub outcome: AckOutcome,
    /// Free text (UTF-8, zero padded); read it with [`CommandAck::reason_str`].
    #[serde(with = "fixed_text")]
    #[schemars(with = "String")]
    pub reason: [u8; ACK_REASON_LEN],
}

impl CommandAck {
    /// The ack of `command`, received at `received_ns`, with `reason`
    /// copied in, truncated to [`ACK_REASON_LEN`] bytes on a char boundary
    /// (so the stored text is always valid UTF-8).
    pub fn new(
        header: Header,
        command: &InterventionCommand,
        outcome: AckOutcome,
        received_ns: u64,
        reason: &str,
    ) -> Self {
        Self {
            header,
            command_id: command.command_id,
            command_sent_ns: command.header.sent_ns,
            received_ns,
            outcome,
            reason: fixed_text::pack(reason),
        }
    }

    /// The reason text, up to the first zero byte. Bytes that are not valid
    /// UTF-8 (a misbehaving peer) end the text instead of panicking.
    pub fn reason_str(&self) -> &str {
        fixed_text::unpack(&self.reason)
    }

    /// Replaces the reason, truncated as in [`CommandAck::new`].
    pub fn set_reason(&mut self, reason: &str) {
        self.reason = fixed_text::pack(reason);
    }
}

impl Default for CommandAck {
    fn default() -> Self {
        Self {
            header: Header::default(),
            command_id: 0,
            command_sent_ns: 0,
            received_ns: 0,
            outcome: AckOutcome::Applied,
            reason: [0; ACK_REASON_LEN],
        }
    }
}

/// serde for fixed text buffers: a string on the wire (serde derives
/// stop at arrays of 32), zero-padded bytes in memory. Packing truncates on
/// a char boundary, so the stored text is always valid UTF-8; unpacking
/// stops at the first zero byte or at bytes that are not UTF-8 (a
/// misbehaving peer), never panicking.
mod fixed_text {
    use serde::{Deserialize, Deserializer, Serializer};

    pub(super) fn pack<const N: usize>(text: &str) -> [u8; N] {
        let mut end = text.len().min(N);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        let mut out = [0u8; N];
        out[..end].copy_from_slice(&text.as_bytes()[..end]);
        out
    }

    pub(super) fn unpack<const N: usize>(bytes: &[u8; N]) -> &str {
        let len = bytes.iter().position(|&b| b == 0).unwrap_or(N);
        match std::str::from_utf8(&bytes[..len]) {
            Ok(text) => text,
            Err(e) => std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(),
        }
    }

    pub(super) fn serialize<S: Serializer, const N: usize>(
        bytes: &[u8; N],
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(unpack(bytes))
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        deserializer: D,
    ) -> Result<[u8; N], D::Error> {
        let text = String::deserialize(deserializer)?;
        Ok(pack(&text))
    }
}

/// serde for floats: human-readable formats (JSON, which has no NaN or
/// infinity) write a non-finite value as `null` and read `null` back as
/// NaN; binary formats carry the float unchanged.
mod json_float {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub(super) fn serialize<S: Serializer>(v: &f64, serializer: S) -> Result<S::Ok, S::Error> {
        if serializer.is_human_readable() {
            v.is_finite().then_some(*v).serialize(serializer)
        } else {
            v.serialize(serializer)
        }
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<f64, D::Error> {
        if deserializer.is_human_readable() {
            Ok(Option::<f64>::deserialize(deserializer)?.unwrap_or(f64::NAN))
        } else {
            f64::deserialize(deserializer)
        }
    }

    /// The same for a pair (positions, velocities, waypoints).
    pub(super) mod pair {
        use serde::{Deserialize, Deserializer, Serialize, Serializer};

        pub(in super::super) fn serialize<S: Serializer>(
            v: &[f64; 2],
            serializer: S,
        ) -> Result<S::Ok, S::Error> {
            if serializer.is_human_readable() {
                v.map(|x| x.is_finite().then_some(x)).serialize(serializer)
            } else {
                v.serialize(serializer)
            }
        }

        pub(in super::super) fn deserialize<'de, D: Deserializer<'de>>(
            deserializer: D,
        ) -> Result<[f64; 2], D::Error> {
            if deserializer.is_human_readable() {
                Ok(<[Option<f64>; 2]>::deserialize(deserializer)?.map(|x| x.unwrap_or(f64::NAN)))
            } else {
                <[f64; 2]>::deserialize(deserializer)
            }
        }
    }
}

/// The station's periodic summary (also its heartbeat).
///
/// v4 carries the lost robots as a [`RobotSet`] of every robot a scenario
/// may hold (512 bytes; v3 had a 256-robot mask, so robots above 256 were
/// never reported lost): each status names every lost robot, so a reader
/// knows them all within one status period of 100 ms.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema, ZeroCopySend,
)]
#[type_name("swarm.StationStatus.v4")]
pub struct StationStatus {
    /// Header; `robot` is 0 (the station), `t` the latest sim time it has seen.
    pub header: Header,
    /// Robots the station watches.
    pub robot_count: u32,
    /// State samples received so far, all robots.
    pub received: u64,
    /// Sequence gaps seen so far (samples missed), all robots.
    pub gaps: u64,
    /// The robots currently considered lost. New in v4 (v1-v3: `lost_mask`,
    /// four words, bit `id - 1` for robots 1-256).
    pub lost: RobotSet,
    /// The run's common start instant (wall clock, ns since the Unix epoch); 0 if none.
    pub start_ns: u64,
    /// Alerts not final yet (open or claimed). New in v2.
    #[serde(default)]
    pub open_alerts: u32,
    /// Whether a hold-all is in force. New in v2.
    #[serde(default)]
    pub holding: bool,
    /// Who started the hold (empty if none). New in v2.
    #[serde(default)]
    pub hold_by: OperatorName,
}

mod supervision;
pub use supervision::{ProcessChange, ProcessEvent, RoleCode};

mod alerts;
pub use alerts::{
    ALERT_MESSAGE_LEN, ALERT_TITLE_LEN, ActionCode, ActionReply, AlertCause, AlertId,
    AlertStateCode, AlertUpdate, ChangeCode, OPERATOR_NAME_LEN, OperatorAction, OperatorName,
    OperatorNameError, REPLY_TEXT_LEN, RefusalCode, ResponseCode, RetractCode, Tier,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ack_reason_truncates_on_char_boundary() {
        // 119 ASCII bytes then a 2-byte char: the char does not fit and is dropped.
        let text = format!("{}é", "a".repeat(119));
        let cmd = InterventionCommand {
            command_id: 7,
            header: Header { sent_ns: 99, ..Header::default() },
            ..Default::default()
        };
        let ack = CommandAck::new(Header::default(), &cmd, AckOutcome::Rejected, 100, &text);
        assert_eq!(ack.reason_str(), "a".repeat(119));
        assert_eq!((ack.command_id, ack.command_sent_ns, ack.received_ns), (7, 99, 100));
        let mut short = CommandAck::default();
        short.set_reason("busy: née");
        assert_eq!(short.reason_str(), "busy: née");
    }

    #[test]
    fn ack_reason_survives_garbage() {
        let mut ack = CommandAck::default();
        ack.set_reason("ok");
        ack.reason[2] = 0xff;
        assert_eq!(ack.reason_str(), "ok");
    }

    #[test]
    fn ack_serde_round_trip() {
        let mut ack =
            CommandAck { command_id: 3, outcome: AckOutcome::Duplicate, ..Default::default() };
        ack.set_reason("seen");
        let json = serde_json::to_string(&ack).unwrap();
        assert!(json.contains("\"seen\""), "{json}");
        let back: CommandAck = serde_json::from_str(&json).unwrap();
        assert_eq!(back, ack);
    }

    #[test]
    fn non_finite_floats_are_json_null_and_come_back_as_nan() {
        let mut state = RobotState {
            header: Header { robot: 2, seq: 7, t: 0.5, sent_ns: 9 },
            position: [1.0, f64::INFINITY],
            velocity: [0.0, 0.0],
            human: HumanTaskStatus::Idle,
            goal_reached: false,
            holding: false,
            command_id: 0,
            human_since: f64::NAN,
        };
        let json = serde_json::to_string(&state).unwrap();
        assert!(json.contains("\"human_since\":null") && json.contains("[1.0,null]"), "{json}");
        let back: RobotState = serde_json::from_str(&json).unwrap();
        assert!(back.human_since.is_nan() && back.position[1].is_nan());
        assert_eq!(back.position[0], 1.0);
        // Binary formats carry the float as it is.
        state.position[1] = -0.0;
        let bytes = postcard::to_allocvec(&state).unwrap();
        let back: RobotState = postcard::from_bytes(&bytes).unwrap();
        assert!(back.human_since.is_nan() && back.position[1].is_sign_negative());
    }

    #[test]
    fn a_command_displays_as_one_log_line() {
        let mut cmd = InterventionCommand {
            command_id: 3,
            episode: 1,
            waypoint: [14.0, 9.5],
            gain: 1.2,
            eps: 0.075,
            ..InterventionCommand::default()
        };
        assert_eq!(
            cmd.to_string(),
            "command 3 episode 1: intervene to (14, 9.5) gain 1.2 eps 0.075"
        );
        cmd.action = CommandAction::Supervise;
        assert_eq!(cmd.to_string(), "command 3 episode 1: supervise");
        cmd.action = CommandAction::Cancel;
        assert_eq!(cmd.to_string(), "command 3 episode 1: cancel");
    }

    #[test]
    fn a_status_names_every_lost_robot_up_to_the_scenario_limit() {
        let mut status = StationStatus { robot_count: 1024, ..StationStatus::default() };
        for robot in [1, 256, 257, 1024] {
            assert!(status.lost.set(robot, true), "{robot}");
        }
        let beyond = crate::scenario::MAX_ROBOTS as u32 + 1;
        assert!(!status.lost.set(0, true) && !status.lost.set(beyond, true));
        assert!(!status.lost.contains(0) && !status.lost.contains(beyond));
        let json = serde_json::to_value(status).unwrap();
        assert_eq!(json["lost"], serde_json::json!([1, 256, 257, 1024]));
        assert_eq!(serde_json::from_value::<StationStatus>(json).unwrap(), status);
        let bytes = postcard::to_allocvec(&status).unwrap();
        assert_eq!(postcard::from_bytes::<StationStatus>(&bytes).unwrap(), status);
    }
}
