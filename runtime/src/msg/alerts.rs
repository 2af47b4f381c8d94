//! Wire types of the alert protocol: the station's alerts, the operators'
//! actions and the station's replies to them.
//!
//! The station arbitrates; these are the fixed-size forms its decisions
//! travel in. An [`AlertUpdate`] is one state change of one alert (or one
//! entry of a snapshot) carrying the whole alert as it stands after the
//! change, so a console applies every update as an upsert by [`AlertId`]
//! and needs no history. An [`OperatorAction`] is one operator's claim,
//! release, response, hold-all, release-all or snapshot request, on its own
//! key (`Topic::OperatorAction(name)`); the station answers each with one
//! [`ActionReply`], which repeats the action, so the replies alone are the
//! record of who asked what, when, and what came of it.
//!
//! Text fields (names, titles, messages) are zero-padded UTF-8 of fixed
//! capacity; a reader of bytes from outside (shared memory, a forged
//! sample) gets at most the valid prefix, never a panic.

use iceoryx2::prelude::ZeroCopySend;
use schemars::JsonSchema;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::{Header, fixed_text, json_float};

/// Longest operator name, in bytes.
pub const OPERATOR_NAME_LEN: usize = 32;
/// Capacity of [`AlertUpdate::title`] in bytes.
pub const ALERT_TITLE_LEN: usize = 96;
/// Capacity of [`AlertUpdate::message`] in bytes.
pub const ALERT_MESSAGE_LEN: usize = 320;
/// Capacity of [`ActionReply::text`] in bytes.
pub const REPLY_TEXT_LEN: usize = 160;

/// An operator's name: 1 to [`OPERATOR_NAME_LEN`] ASCII letters, digits,
/// `-` or `_`, so it is one level of a key (`.../operator/<name>/action`)
/// on both transports. Fixed-size (zero padded), so it fits a wire type and
/// a [`Topic`](crate::topic::Topic) stays `Copy`.
#[repr(C)]
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, ZeroCopySend)]
#[type_name("swarm.OperatorName.v1")]
pub struct OperatorName {
    bytes: [u8; OPERATOR_NAME_LEN],
}

/// A string that cannot name an operator.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("operator name {0:?} is not 1..={OPERATOR_NAME_LEN} of A-Z a-z 0-9 _ -")]
pub struct OperatorNameError(pub String);

impl OperatorName {
    /// The name `name`, if it may name an operator.
    pub fn new(name: &str) -> Result<Self, OperatorNameError> {
        if !Self::is_valid(name) {
            return Err(OperatorNameError(name.to_owned()));
        }
        Ok(Self { bytes: fixed_text::pack(name) })
    }

    /// Whether `name` may name an operator.
    pub fn is_valid(name: &str) -> bool {
        (1..=OPERATOR_NAME_LEN).contains(&name.len())
            && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
    }

    /// The name; empty for the empty (default) name. Bytes from outside
    /// that are no name give their valid prefix (check with
    /// [`OperatorName::is_well_formed`]).
    pub fn as_str(&self) -> &str {
        fixed_text::unpack(&self.bytes)
    }

    /// Whether the bytes hold a valid name (a forged sample may not).
    pub fn is_well_formed(&self) -> bool {
        let text = self.as_str();
        Self::is_valid(text) && self.bytes[text.len()..].iter().all(|&b| b == 0)
    }

    /// Whether this is the empty name (no operator).
    pub fn is_empty(&self) -> bool {
        self.bytes[0] == 0
    }
}

impl std::fmt::Display for OperatorName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::fmt::Debug for OperatorName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

impl Serialize for OperatorName {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.as_str())
    }
}

/// Reads an empty string as the empty name and anything else only if it
/// is a valid name: a malformed name from the network fails to decode.
impl<'de> Deserialize<'de> for OperatorName {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        if text.is_empty() {
            return Ok(Self::default());
        }
        Self::new(&text).map_err(serde::de::Error::custom)
    }
}

impl JsonSchema for OperatorName {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "OperatorName".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "type": "string",
            "maxLength": OPERATOR_NAME_LEN,
            "pattern": "^[A-Za-z0-9_-]*$"
        })
    }
}

/// Identity of an alert, unique in a deployment and across deployments.
///
/// A struct of integers rather than a hash or a string: exact (no
/// collision, unlike a 64-bit hash of the parts), fixed-size, and a pure
/// function of facts every station incarnation derives alike: the
/// deployment's start instant, the robot, its episode number and how many
/// alerts that episode had before. A station that restarts and is fed the
/// same episodes gives the same ids.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Default,
    Serialize,
    Deserialize,
    JsonSchema,
    ZeroCopySend,
)]
#[type_name("swarm.AlertId.v2")]
pub struct AlertId {
    /// The deployment's common start instant (wall ns since the Unix epoch).
    pub deployment_start_ns: u64,
    /// Robot, 1-based.
    pub robot: u32,
    /// The robot's episode, 1-based.
    pub episode: u32,
    /// 0 for the episode's first alert, +1 for each alert that supersedes
    /// one of the same episode (robot lost, human task failed).
    pub revision: u32,
    /// The station shard that raised it and owns it
    /// ([`crate::shard::Shard::number`]; 0 for an unsharded station). New
    /// in v2; it fills what was padding, so the size is unchanged.
    #[serde(default)]
    pub shard: u16,
}

impl std::fmt::Display for AlertId {
    /// The short form a console shows, `r2-e1` or `r2-e1.1`, and `s1/r2-e1`
    /// for an alert of shard 1: within one deployment the start instant
    /// adds nothing a person needs.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.shard > 0 {
            write!(f, "s{}/", self.shard)?;
        }
        write!(f, "r{}-e{}", self.robot, self.episode)?;
        if self.revision > 0 {
            write!(f, ".{}", self.revision)?;
        }
        Ok(())
    }
}

wire_enum! {
    /// How urgent an alert is; ordered, `Error` highest.
    Tier => "swarm.Tier.v1" as "snake_case" {
        /// The forecast's pre-alert: nothing crossed yet, but the decision
        /// information is likely to cross soon.
        #[default]
        Info = 0,
        /// The decision information crossed the threshold.
        Warning = 1,
        /// The robot was lost, its human task failed, or nobody claimed the
        /// alert within the escalation delay.
        Error = 2,
    }
}

impl PartialOrd for Tier {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Tier {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (*self as u8).cmp(&(*other as u8))
    }
}

wire_enum! {
    /// What raised an alert.
    AlertCause => "swarm.AlertCause.v2" as "snake_case" {
        /// The robot's decision information crossed the threshold.
        #[default]
        Crossing = 0,
        /// The robot went silent while a decision about it was pending.
        Lost = 1,
        /// The human task answering the episode ran out of time.
        TaskTimedOut = 2,
        /// The robot refused the command of the episode.
        TaskRejected = 3,
        /// The station's forecast says the decision information is likely
        /// to cross the threshold soon (an info-tier pre-alert). New in v2.
        Forecast = 4,
    }
}

wire_enum! {
    /// Where an alert stands.
    AlertStateCode => "swarm.AlertState.v1" as "snake_case" {
        /// Waiting for someone to claim or answer it.
        #[default]
        Open = 0,
        /// An operator (`by`) has it until `until`.
        Claimed = 1,
        /// Answered by `by` (final).
        Responded = 2,
        /// Taken back without an answer (final; `retract` says why).
        Retracted = 3,
        /// Still unanswered when the run ended (final).
        Expired = 4,
    }
}

wire_enum! {
    /// What changed about an alert.
    ChangeCode => "swarm.AlertChange.v1" as "snake_case" {
        /// Raised.
        #[default]
        Raised = 0,
        /// Claimed.
        Claimed = 1,
        /// The holder renewed its lease.
        Renewed = 2,
        /// The holder gave it back.
        Released = 3,
        /// The holder's lease ran out.
        LeaseExpired = 4,
        /// Waited unclaimed past the escalation delay: now error tier.
        Escalated = 5,
        /// Answered.
        Responded = 6,
        /// Taken back.
        Retracted = 7,
        /// The run ended before anyone answered.
        Expired = 8,
        /// Nothing changed: an entry of the snapshot a console asked for.
        Snapshot = 9,
    }
}

wire_enum! {
    /// Why an alert was taken back.
    RetractCode => "swarm.RetractReason.v2" as "snake_case" {
        /// Not retracted.
        #[default]
        None = 0,
        /// The robot recovered before anyone answered.
        Recovered = 1,
        /// A newer alert about the same robot replaced it (`superseded_by`).
        Superseded = 2,
        /// The human task it was about ended.
        TaskEnded = 3,
        /// Its shard took the robot over while the robot's own shard was
        /// lost, and handed it back when that shard was heard again: the
        /// robot's own shard decides about it from then on. New in v2.
        HandedBack = 4,
    }
}

wire_enum! {
    /// A person's answer to an alert, without its data.
    ResponseCode => "swarm.Response.v1" as "snake_case" {
        /// No answer (an action that is not a response).
        #[default]
        None = 0,
        /// Run the human task to the scenario's suggested waypoint.
        InterveneSuggested = 1,
        /// Run the human task to the waypoint given with it.
        InterveneAt = 2,
        /// Leave the robot to its own tasks.
        Supervise = 3,
        /// End the robot's running human task.
        Cancel = 4,
    }
}

impl ResponseCode {
    /// The bit of this answer in [`AlertUpdate::allowed`] (0 for `None`).
    pub fn bit(self) -> u8 {
        match self {
            ResponseCode::None => 0,
            other => 1 << (other as u8 - 1),
        }
    }

    /// The answers, in the order consoles list them.
    pub const ANSWERS: [ResponseCode; 4] = [
        ResponseCode::InterveneSuggested,
        ResponseCode::InterveneAt,
        ResponseCode::Supervise,
        ResponseCode::Cancel,
    ];
}

wire_enum! {
    /// What an operator asks for.
    ActionCode => "swarm.ActionKind.v1" as "snake_case" {
        /// "I have this one": take the alert, or renew the lease on it.
        #[default]
        Claim = 0,
        /// Give a claimed alert back to everyone.
        Release = 1,
        /// Answer the alert (`response`, `waypoint`).
        Respond = 2,
        /// Every robot stops and holds its position until released.
        HoldAll = 3,
        /// End the hold.
        ReleaseAll = 4,
        /// Send every alert not final yet as a snapshot entry (a console
        /// that joins late).
        Snapshot = 5,
    }
}

impl ActionCode {
    /// Whether the action is about one alert (claim, release, respond),
    /// which only the shard that owns it takes; the others (hold-all,
    /// release-all, snapshot) are every shard's.
    pub fn names_alert(self) -> bool {
        matches!(self, ActionCode::Claim | ActionCode::Release | ActionCode::Respond)
    }
}

wire_enum! {
    /// Why the station refused an action.
    RefusalCode => "swarm.Refusal.v1" as "snake_case" {
        /// Not refused.
        #[default]
        None = 0,
        /// The operator name is not a valid name.
        BadOperatorName = 1,
        /// The request id was used before for a different action.
        RequestIdReused = 2,
        /// No such alert.
        UnknownAlert = 3,
        /// Another operator (`by`) holds the alert.
        ClaimedByOther = 4,
        /// The alert was answered (by `by`).
        AlreadyResponded = 5,
        /// The alert was taken back.
        Retracted = 6,
        /// The run ended before the alert was answered.
        Expired = 7,
        /// Release of an alert the operator does not hold.
        NotClaimedByYou = 8,
        /// The alert does not allow this answer.
        NotAllowed = 9,
        /// The picked waypoint breaks a rule (outside the arena, inside an
        /// obstacle's safety distance, not finite).
        Waypoint = 10,
        /// Hold-all while every robot already holds (since `by` asked).
        AlreadyHolding = 11,
        /// Release-all while no hold is on.
        NotHolding = 12,
        /// The action's fields make no action (an unknown kind or answer byte).
        Malformed = 13,
        /// The action came on another operator's key.
        WrongKey = 14,
    }
}

/// One state change of one alert, with the alert as it stands after it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema, ZeroCopySend)]
#[type_name("swarm.AlertUpdate.v5")]
pub struct AlertUpdate {
    /// Header; `robot` the alert's robot, `seq` the station's count of
    /// updates, `t` when the change happened (the arbiter's time, s).
    pub header: Header,
    /// What changed.
    pub change: ChangeCode,
    /// Identity.
    pub id: AlertId,
    /// Urgency.
    pub tier: Tier,
    /// What raised it.
    pub cause: AlertCause,
    /// Whether it was raised to error tier for waiting unclaimed.
    pub escalated: bool,
    /// Where it stands.
    pub state: AlertStateCode,
    /// The holder (claimed) or the operator who answered (responded).
    pub by: OperatorName,
    /// When the holder's lease runs out (claimed); NaN otherwise.
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub until: f64,
    /// The answer (responded).
    pub response: ResponseCode,
    /// The answer's waypoint (responded with `InterveneAt`); NaN otherwise.
    #[serde(with = "json_float::pair")]
    #[schemars(with = "[Option<f64>; 2]")]
    pub waypoint: [f64; 2],
    /// The command the answer produced (responded); 0 otherwise.
    pub command_id: u64,
    /// Why it was taken back (retracted).
    pub retract: RetractCode,
    /// The alert that replaced it (retracted as superseded).
    pub superseded_by: AlertId,
    /// When it reached its final state; NaN before.
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub settled_at: f64,
    /// Decision information Z when it was raised (m).
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub decision_info: f64,
    /// Threshold Z is compared with (m).
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub threshold: f64,
    /// The robot's position when it was raised (m).
    #[serde(with = "json_float::pair")]
    #[schemars(with = "[Option<f64>; 2]")]
    pub position: [f64; 2],
    /// The scenario's waypoint for the robot; NaN if it suggests none.
    #[serde(with = "json_float::pair")]
    #[schemars(with = "[Option<f64>; 2]")]
    pub suggested_waypoint: [f64; 2],
    /// The answers it allows: the bits of [`ResponseCode::bit`].
    pub allowed: u8,
    /// When it was raised (the arbiter's time, s).
    #[serde(with = "json_float")]
    #[schemars(with = "Option<f64>")]
    pub raised_at: f64,
    /// One line (UTF-8, zero padded; read with [`AlertUpdate::title_str`]).
    #[serde(with = "fixed_text")]
    #[schemars(with = "String")]
    pub title: [u8; ALERT_TITLE_LEN],
    /// What happened and what a person may do ([`AlertUpdate::message_str`]).
    #[serde(with = "fixed_text")]
    #[schemars(with = "String")]
    pub message: [u8; ALERT_MESSAGE_LEN],
}

impl Default for AlertUpdate {
    fn default() -> Self {
        Self {
            header: Header::default(),
            change: ChangeCode::Raised,
            id: AlertId::default(),
            tier: Tier::Info,
            cause: AlertCause::Crossing,
            escalated: false,
            state: AlertStateCode::Open,
            by: OperatorName::default(),
            until: f64::NAN,
            response: ResponseCode::None,
            waypoint: [f64::NAN; 2],
            command_id: 0,
            retract: RetractCode::None,
            superseded_by: AlertId::default(),
            settled_at: f64::NAN,
            decision_info: f64::NAN,
            threshold: f64::NAN,
            position: [f64::NAN; 2],
            suggested_waypoint: [f64::NAN; 2],
            allowed: 0,
            raised_at: f64::NAN,
            title: [0; ALERT_TITLE_LEN],
            message: [0; ALERT_MESSAGE_LEN],
        }
    }
}

impl AlertUpdate {
    /// The title, truncated to its valid UTF-8 prefix.
    pub fn title_str(&self) -> &str {
        fixed_text::unpack(&self.title)
    }

    /// The message, truncated to its valid UTF-8 prefix.
    pub fn message_str(&self) -> &str {
        fixed_text::unpack(&self.message)
    }

    /// Sets the title and the message, each truncated on a char boundary.
    pub fn set_text(&mut self, title: &str, message: &str) {
        self.title = fixed_text::pack(title);
        self.message = fixed_text::pack(message);
    }

    /// Whether the alert allows `response`.
    pub fn allows(&self, response: ResponseCode) -> bool {
        response != ResponseCode::None && self.allowed & response.bit() != 0
    }

    /// Whether the alert never changes again.
    pub fn is_final(&self) -> bool {
        matches!(
            self.state,
            AlertStateCode::Responded | AlertStateCode::Retracted | AlertStateCode::Expired
        )
    }
}

/// One action of one operator, on its own key.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema, ZeroCopySend)]
#[type_name("swarm.OperatorAction.v3")]
pub struct OperatorAction {
    /// Header; `robot` the alert's robot (0 for hold-all, release-all and
    /// snapshot), `seq` the operator's count of sends, `t` its sim time,
    /// `sent_ns` the send instant (the station measures from it).
    pub header: Header,
    /// The operator; must match the key it comes on.
    pub operator: OperatorName,
    /// Unique per operator name across its restarts; re-sends repeat it.
    pub request: u64,
    /// What it asks for.
    pub action: ActionCode,
    /// The alert (claim, release, respond).
    pub alert: AlertId,
    /// The answer (respond).
    pub response: ResponseCode,
    /// The picked waypoint (respond with `InterveneAt`); NaN otherwise.
    #[serde(with = "json_float::pair")]
    #[schemars(with = "[Option<f64>; 2]")]
    pub waypoint: [f64; 2],
}

impl Default for OperatorAction {
    fn default() -> Self {
        Self {
            header: Header::default(),
            operator: OperatorName::default(),
            request: 0,
            action: ActionCode::Claim,
            alert: AlertId::default(),
            response: ResponseCode::None,
            waypoint: [f64::NAN; 2],
        }
    }
}

/// The station's answer to one [`OperatorAction`], repeating it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema, ZeroCopySend)]
#[type_name("swarm.ActionReply.v3")]
pub struct ActionReply {
    /// Header; `robot` the alert's robot (0 if none), `seq` the station's
    /// count of replies, `t` when the action was first applied (s).
    pub header: Header,
    /// The operator that asked.
    pub operator: OperatorName,
    /// Its request id.
    pub request: u64,
    /// What it asked for.
    pub action: ActionCode,
    /// The alert it was about.
    pub alert: AlertId,
    /// The answer it gave (respond).
    pub response: ResponseCode,
    /// The answer's waypoint; NaN if none.
    #[serde(with = "json_float::pair")]
    #[schemars(with = "[Option<f64>; 2]")]
    pub waypoint: [f64; 2],
    /// Whether it was accepted.
    pub accepted: bool,
    /// Why not, if refused.
    pub refusal: RefusalCode,
    /// Who holds or answered the alert, or who started the hold (refusals
    /// that name another operator).
    pub by: OperatorName,
    /// The action's `header.sent_ns`, echoed.
    pub action_sent_ns: u64,
    /// The refusal in words, or what was done ([`ActionReply::text_str`]).
    #[serde(with = "fixed_text")]
    #[schemars(with = "String")]
    pub text: [u8; REPLY_TEXT_LEN],
}

impl Default for ActionReply {
    fn default() -> Self {
        Self {
            header: Header::default(),
            operator: OperatorName::default(),
            request: 0,
            action: ActionCode::Claim,
            alert: AlertId::default(),
            response: ResponseCode::None,
            waypoint: [f64::NAN; 2],
            accepted: false,
            refusal: RefusalCode::None,
            by: OperatorName::default(),
            action_sent_ns: 0,
            text: [0; REPLY_TEXT_LEN],
        }
    }
}

impl ActionReply {
    /// The text, truncated to its valid UTF-8 prefix.
    pub fn text_str(&self) -> &str {
        fixed_text::unpack(&self.text)
    }

    /// Sets the text, truncated on a char boundary.
    pub fn set_text(&mut self, text: &str) {
        self.text = fixed_text::pack(text);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operator_names_follow_the_key_rule_and_forged_bytes_are_caught() {
        for good in ["a", "ana-1", "B_2", &"x".repeat(OPERATOR_NAME_LEN)] {
            let name = OperatorName::new(good).unwrap();
            assert_eq!(name.as_str(), good);
            assert!(name.is_well_formed());
        }
        for bad in ["", "a b", "a/b", "a.b", "é", &"x".repeat(OPERATOR_NAME_LEN + 1)] {
            assert!(OperatorName::new(bad).is_err(), "{bad:?}");
        }
        // Bytes from shared memory: garbage after the name, or no valid UTF-8.
        let mut forged = OperatorName::new("ana").unwrap();
        forged.bytes[5] = b'x';
        assert!(!forged.is_well_formed());
        forged.bytes = [0xff; OPERATOR_NAME_LEN];
        assert_eq!(forged.as_str(), "");
        assert!(!forged.is_well_formed());
        // A malformed name from the network fails to decode.
        assert!(serde_json::from_str::<OperatorName>("\"a/b\"").is_err());
        assert!(serde_json::from_str::<OperatorName>("\"\"").unwrap().is_empty());
        let json = serde_json::to_string(&OperatorName::new("bo").unwrap()).unwrap();
        assert_eq!(json, "\"bo\"");
    }

    #[test]
    fn allowed_answers_are_bits_and_texts_truncate_on_char_boundaries() {
        let mut u = AlertUpdate {
            allowed: ResponseCode::Supervise.bit() | ResponseCode::Cancel.bit(),
            ..AlertUpdate::default()
        };
        assert!(u.allows(ResponseCode::Supervise) && u.allows(ResponseCode::Cancel));
        assert!(!u.allows(ResponseCode::InterveneAt) && !u.allows(ResponseCode::None));
        let long = "é".repeat(ALERT_MESSAGE_LEN);
        u.set_text("title", &long);
        assert_eq!(u.title_str(), "title");
        assert_eq!(u.message_str().len(), ALERT_MESSAGE_LEN);
        let json = serde_json::to_string(&u).unwrap();
        let back: AlertUpdate = serde_json::from_str(&json).unwrap();
        assert_eq!((back.title_str(), back.message_str()), (u.title_str(), u.message_str()));
        assert!(back.until.is_nan() && back.waypoint[0].is_nan());
        assert_eq!(Tier::Error.max(Tier::Warning), Tier::Error);
        assert_eq!(ActionCode::try_from(5), Ok(ActionCode::Snapshot));
        let unknown = ActionCode::try_from(6).unwrap_err();
        assert_eq!(unknown.to_string(), "byte 6 is no swarm.ActionKind.v1");
    }
}
