//! Decoding recorded bus messages by their channel's schema name.
//!
//! A recording names each bus channel's schema after its wire type's
//! versioned name (`swarm.RobotState.v3`). [`decoder`] maps every name this
//! build reads to the function that turns a message's JSON into a
//! [`Payload`]: the current version of each recorded type, and every older
//! version a recording of an earlier build may hold.
//!
//! The rule for a version bump: the old name keeps an entry here, with a
//! decoder into the current type, so recordings of older builds stay
//! readable. If the old JSON is the new one without the fields the bump
//! added (each with a serde default), the current struct reads it and the
//! decoder refuses what the old version could not hold (the added fields,
//! and values it had not yet, such as a new enum variant); otherwise the old
//! struct stays here as a private copy with a conversion to the new type.
//!
//! Old versions read today, all by the current struct:
//!
//! * `swarm.RobotState.v1`: no `holding` (false);
//! * `swarm.InterventionCommand.v1`: no `Hold` or `Release` action;
//! * `swarm.StationStatus.v3` and `.v2` (the same fields): the lost robots
//!   as `lost_mask`, four words with bit `id - 1` for robots 1-256, in
//!   place of the set `lost`;
//! * `swarm.StationStatus.v1`: that, and no `open_alerts`, `holding`,
//!   `hold_by` (0, false, no operator);
//! * `swarm.InterventionRequest.v2` and `.v1` (the same fields): no
//!   `Forecast` or `ForecastCleared` action, no `p_within_5s` (NaN);
//! * `swarm.AlertUpdate.v4`: no `HandedBack` retraction;
//! * `swarm.AlertUpdate.v3`: that, and alert ids without `shard` (0: an
//!   unsharded station's);
//! * `swarm.AlertUpdate.v2` and `.v1` (the same fields): that, and no
//!   `Forecast` cause;
//! * `swarm.ActionReply.v2` and `.v1` (the same fields; v2 marked the
//!   checked receivers): the alert id without `shard`;
//! * `swarm.DecisionState.v3`: no `sideways_offset` (NaN);
//! * `swarm.DecisionState.v2` and `.v1` (the same fields): no forecast
//!   (`forecast_t`, `p_within_5s`, `p_within_10s`, `eta_p10_s`,
//!   `eta_p50_s`, `eta_p90_s`) and no `sideways_offset` (all NaN);
//! * the version before each current one ([`SAME_LAYOUT`]): the same
//!   fields. That bump marks that receivers check every field (enum and
//!   bool bytes, bounds, the writer), so a process of an older build,
//!   which does not, cannot open this build's services; what it recorded
//!   reads as it is.

use serde::de::{DeserializeOwned, Error as _};
use serde_json::Value;
use swarm_runtime::bus::Message;
use swarm_runtime::envelope::{Payload, Wire};
use swarm_runtime::msg::{
    ActionReply, AlertCause, AlertId, AlertUpdate, CommandAction, DecisionState,
    InterventionCommand, InterventionRequest, RequestAction, RetractCode, RobotSet, RobotState,
    StationStatus,
};
use swarm_runtime::topic::TopicKind;

use crate::metadata::MESSAGE_KINDS;

/// Turns one message's JSON into the payload it carries.
pub type Decode = fn(&[u8]) -> Result<Payload, serde_json::Error>;

/// The older versions this build reads, with their decoders (see the
/// module docs).
const OLD_VERSIONS: [(&str, Decode); 16] = [
    ("swarm.RobotState.v1", robot_state_v1),
    ("swarm.InterventionCommand.v1", command_v1),
    ("swarm.StationStatus.v3", status_v3),
    ("swarm.StationStatus.v2", status_v3),
    ("swarm.StationStatus.v1", status_v1),
    ("swarm.InterventionRequest.v2", request_v2),
    ("swarm.InterventionRequest.v1", request_v2),
    ("swarm.AlertUpdate.v4", alert_v4),
    ("swarm.AlertUpdate.v3", alert_v3),
    ("swarm.AlertUpdate.v2", alert_v2),
    ("swarm.AlertUpdate.v1", alert_v2),
    ("swarm.DecisionState.v3", decision_v3),
    ("swarm.DecisionState.v2", decision_v2),
    ("swarm.DecisionState.v1", decision_v2),
    ("swarm.ActionReply.v2", reply_v2),
    ("swarm.ActionReply.v1", reply_v2),
];

/// The names of the versions before the current ones that differ only in
/// that name, with their message kind: read by the current decoder.
const SAME_LAYOUT: [(&str, TopicKind); 4] = [
    ("swarm.RobotState.v2", TopicKind::RobotState),
    ("swarm.InterventionCommand.v3", TopicKind::Command),
    ("swarm.CommandAck.v1", TopicKind::CommandAck),
    ("swarm.ProcessEvent.v1", TopicKind::Supervision),
];

/// Decodes a message of this build's version of `T`.
fn current<T: Message + Wire>(data: &[u8]) -> Result<Payload, serde_json::Error> {
    serde_json::from_slice::<T>(data).map(Wire::wrap)
}

/// Reads an old version's JSON with the current struct `T`; an error if it
/// has one of the fields the old version lacks (`added`).
fn without<T: DeserializeOwned>(data: &[u8], added: &[&str]) -> Result<T, serde_json::Error> {
    without_fields(serde_json::from_slice(data)?, added)
}

/// [`without`] of an old version's JSON already read (and converted).
fn without_fields<T: DeserializeOwned>(
    value: Value,
    added: &[&str],
) -> Result<T, serde_json::Error> {
    if let Some(field) = added.iter().find(|field| value.get(**field).is_some()) {
        return Err(serde_json::Error::custom(format!(
            "field `{field}` is newer than this version"
        )));
    }
    serde_json::from_value(value)
}

/// `swarm.RobotState.v1`: v2 without `holding`.
fn robot_state_v1(data: &[u8]) -> Result<Payload, serde_json::Error> {
    without::<RobotState>(data, &["holding"]).map(Payload::RobotState)
}

/// `swarm.InterventionCommand.v1`: v2 without the `Hold` and `Release`
/// actions (same fields).
fn command_v1(data: &[u8]) -> Result<Payload, serde_json::Error> {
    let command = without::<InterventionCommand>(data, &[])?;
    if matches!(command.action, CommandAction::Hold | CommandAction::Release) {
        return Err(serde_json::Error::custom(format!(
            "action {:?} is newer than swarm.InterventionCommand.v1",
            command.action
        )));
    }
    Ok(Payload::Command(command))
}

/// `swarm.StationStatus.v3` (and v2, the same fields): v4 with the lost
/// robots as a 256-robot mask.
fn status_v3(data: &[u8]) -> Result<Payload, serde_json::Error> {
    status_with_mask(data, &[])
}

/// `swarm.StationStatus.v1`: v2 without `open_alerts`, `holding`, `hold_by`.
fn status_v1(data: &[u8]) -> Result<Payload, serde_json::Error> {
    status_with_mask(data, &["open_alerts", "holding", "hold_by"])
}

/// A status of v1-v3: `lost_mask` (bit `id - 1` of four words) becomes the
/// set `lost`; an error if it has `lost` already or one of `added`.
fn status_with_mask(data: &[u8], added: &[&str]) -> Result<Payload, serde_json::Error> {
    let mut value: Value = serde_json::from_slice(data)?;
    let Some(fields) = value.as_object_mut() else {
        return Err(serde_json::Error::custom("a status is a JSON object"));
    };
    if fields.contains_key("lost") {
        return Err(serde_json::Error::custom("field `lost` is newer than this version"));
    }
    let mask =
        fields.remove("lost_mask").ok_or_else(|| serde_json::Error::missing_field("lost_mask"))?;
    let mask: [u64; 4] = serde_json::from_value(mask)?;
    let lost: RobotSet = (0u32..256)
        .filter(|&i| mask[(i / 64) as usize] >> (i % 64) & 1 == 1)
        .map(|i| i + 1)
        .collect();
    fields.insert("lost".into(), serde_json::to_value(lost)?);
    without_fields::<StationStatus>(value, added).map(Payload::Status)
}

/// `swarm.InterventionRequest.v2` (and v1, the same fields): v3 without
/// the forecast's actions and `p_within_5s`.
fn request_v2(data: &[u8]) -> Result<Payload, serde_json::Error> {
    let request = without::<InterventionRequest>(data, &["p_within_5s"])?;
    if matches!(request.action, RequestAction::Forecast | RequestAction::ForecastCleared) {
        return Err(serde_json::Error::custom(format!(
            "action {:?} is newer than swarm.InterventionRequest.v2",
            request.action
        )));
    }
    Ok(Payload::Request(request))
}

/// An alert id of a version before shards: it has no `shard` (read as 0).
fn unsharded(id: &AlertId, version: &str) -> Result<(), serde_json::Error> {
    if id.shard == 0 {
        return Ok(());
    }
    Err(serde_json::Error::custom(format!("an alert id's `shard` is newer than {version}")))
}

/// An alert update of a version before the handback (`version`).
fn unreturned_alert(data: &[u8], version: &str) -> Result<AlertUpdate, serde_json::Error> {
    let update = without::<AlertUpdate>(data, &[])?;
    if update.retract == RetractCode::HandedBack {
        return Err(serde_json::Error::custom(format!(
            "retraction HandedBack is newer than {version}"
        )));
    }
    Ok(update)
}

/// `swarm.AlertUpdate.v4`: v5 without the `HandedBack` retraction.
fn alert_v4(data: &[u8]) -> Result<Payload, serde_json::Error> {
    unreturned_alert(data, "swarm.AlertUpdate.v4").map(Payload::Alert)
}

/// An alert update of a version before shards (`version`).
fn unsharded_alert(data: &[u8], version: &str) -> Result<AlertUpdate, serde_json::Error> {
    let update = unreturned_alert(data, version)?;
    unsharded(&update.id, version)?;
    unsharded(&update.superseded_by, version)?;
    Ok(update)
}

/// `swarm.AlertUpdate.v3`: v4 with alert ids without `shard`.
fn alert_v3(data: &[u8]) -> Result<Payload, serde_json::Error> {
    unsharded_alert(data, "swarm.AlertUpdate.v3").map(Payload::Alert)
}

/// `swarm.ActionReply.v2` (and v1): v3 with an alert id without `shard`.
fn reply_v2(data: &[u8]) -> Result<Payload, serde_json::Error> {
    let reply = without::<ActionReply>(data, &[])?;
    unsharded(&reply.alert, "swarm.ActionReply.v2")?;
    Ok(Payload::Reply(reply))
}

/// `swarm.AlertUpdate.v2` (and v1, the same fields): v3 without the
/// `Forecast` cause.
fn alert_v2(data: &[u8]) -> Result<Payload, serde_json::Error> {
    let update = unsharded_alert(data, "swarm.AlertUpdate.v2")?;
    if update.cause == AlertCause::Forecast {
        return Err(serde_json::Error::custom("cause Forecast is newer than swarm.AlertUpdate.v2"));
    }
    Ok(Payload::Alert(update))
}

/// `swarm.DecisionState.v3`: v4 without `sideways_offset`.
fn decision_v3(data: &[u8]) -> Result<Payload, serde_json::Error> {
    without::<DecisionState>(data, &["sideways_offset"]).map(Payload::Decision)
}

/// `swarm.DecisionState.v2` (and v1, the same fields): v3 without the
/// forecast.
fn decision_v2(data: &[u8]) -> Result<Payload, serde_json::Error> {
    let added = [
        "forecast_t",
        "p_within_5s",
        "p_within_10s",
        "eta_p10_s",
        "eta_p50_s",
        "eta_p90_s",
        "sideways_offset",
    ];
    without::<DecisionState>(data, &added).map(Payload::Decision)
}

/// Every schema name this build decodes, with its decoder: the current
/// versions, then the older ones.
fn decoders() -> impl Iterator<Item = (&'static str, Decode)> {
    let this_build = MESSAGE_KINDS.into_iter().filter_map(|kind| {
        swarm_runtime::by_message_type!(kind,
            T => Some((T::TYPE_NAME, current::<T> as Decode)),
            events => None)
    });
    let same_layout = SAME_LAYOUT.into_iter().filter_map(|(old, kind)| {
        swarm_runtime::by_message_type!(kind, T => Some((old, current::<T> as Decode)), events => None)
    });
    this_build.chain(same_layout).chain(OLD_VERSIONS)
}

/// The decoder of schema `name`, if this build reads it.
pub fn decoder(name: &str) -> Option<Decode> {
    decoders().find(|(known, _)| *known == name).map(|(_, decode)| decode)
}

/// Whether this build reads messages of kind `kind` (a [`Message::KIND`],
/// e.g. `RobotState`) recorded as schema `name`: the current version or an
/// older one it still decodes.
pub fn reads(kind: &str, name: &str) -> bool {
    let names_kind = name
        .strip_prefix("swarm.")
        .and_then(|rest| rest.rsplit_once(".v"))
        .is_some_and(|(named, _)| named == kind);
    names_kind && decoder(name).is_some()
}

/// The schema names this build reads, comma separated (for error messages).
pub fn known_schemas() -> String {
    decoders().map(|(name, _)| name).collect::<Vec<_>>().join(", ")
}

/// Whether `name` has the form of a bus wire type's name,
/// `swarm.<Type>.v<N>`, whether or not this build reads it.
pub fn is_wire_schema(name: &str) -> bool {
    let Some(rest) = name.strip_prefix("swarm.") else { return false };
    let Some((kind, version)) = rest.rsplit_once(".v") else { return false };
    !kind.is_empty()
        && !kind.contains('.')
        && !version.is_empty()
        && version.bytes().all(|b| b.is_ascii_digit())
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_runtime::msg::OperatorName;
    use swarm_runtime::topic::TopicKind;

    const STATE_V1: &[u8] = br#"{"header":{"robot":2,"seq":5,"t":null,"sent_ns":9},
        "position":[1.0,null],"velocity":[0.0,0.0],"human":"Idle","goal_reached":false,
        "command_id":0,"human_since":null}"#;

    #[test]
    fn every_current_type_decodes_by_its_name() {
        // 9 recorded kinds, 4 also by a previous name of the same fields,
        // and 16 older versions.
        assert_eq!(decoders().count(), 29);
        for (kind, name) in crate::metadata::wire_versions() {
            assert!(decoder(&name).is_some() && reads(&kind, &name), "{kind} {name}");
        }
        for (old, kind) in SAME_LAYOUT {
            let (kind, current) = swarm_runtime::by_message_type!(kind,
                T => (T::KIND, T::TYPE_NAME), events => unreachable!("no event is recorded"));
            assert!(old != current && reads(kind, old), "{old} is read as {current}");
        }
        let Ok(Payload::RobotState(mut state)) = robot_state_v1(STATE_V1) else { panic!() };
        state.holding = true;
        let json = serde_json::to_vec(&state).unwrap();
        let decode = decoder(RobotState::TYPE_NAME).unwrap();
        let Payload::RobotState(back) = decode(&json).unwrap() else { panic!("not a state") };
        assert!(back.holding);
        assert_eq!(decode(&json).unwrap().kind(), TopicKind::RobotState);
        assert!(decode(b"{}").is_err());
        let mut alert = AlertUpdate::default();
        alert.set_text("robot 2", "Z crossed");
        let decode = decoder(AlertUpdate::TYPE_NAME).unwrap();
        assert_eq!(decode(&serde_json::to_vec(&alert).unwrap()).unwrap().kind(), TopicKind::Alerts);
        let reply = ActionReply::default();
        let decode = decoder(ActionReply::TYPE_NAME).unwrap();
        assert_eq!(decode(&serde_json::to_vec(&reply).unwrap()).unwrap().kind(), TopicKind::Reply);
    }

    #[test]
    fn v1_robot_states_read_as_not_holding() {
        let decode = decoder("swarm.RobotState.v1").unwrap();
        let Payload::RobotState(state) = decode(STATE_V1).unwrap() else { panic!("not a state") };
        assert_eq!((state.header.seq, state.holding), (5, false));
        assert!(state.header.t.is_nan() && state.position[1].is_nan());
        let v2 = serde_json::to_vec(&state).unwrap();
        let err = decode(&v2).unwrap_err().to_string();
        assert!(err.contains("holding"), "{err}");
    }

    #[test]
    fn v1_commands_read_without_hold_or_release() {
        let decode = decoder("swarm.InterventionCommand.v1").unwrap();
        let mut command = InterventionCommand { command_id: 4, episode: 1, ..Default::default() };
        for action in [CommandAction::Intervene, CommandAction::Supervise, CommandAction::Cancel] {
            command.action = action;
            let back = decode(&serde_json::to_vec(&command).unwrap()).unwrap();
            assert_eq!(back, Payload::Command(command));
        }
        for action in [CommandAction::Hold, CommandAction::Release] {
            command.action = action;
            let err = decode(&serde_json::to_vec(&command).unwrap()).unwrap_err().to_string();
            assert!(err.contains("newer than swarm.InterventionCommand.v1"), "{err}");
        }
    }

    #[test]
    fn v1_statuses_read_without_alerts_or_hold() {
        let decode = decoder("swarm.StationStatus.v1").unwrap();
        let json = br#"{"header":{"robot":0,"seq":1,"t":0.5,"sent_ns":0},"robot_count":3,
            "received":10,"gaps":0,"lost_mask":[4,0,0,0],"start_ns":0}"#;
        let Payload::Status(status) = decode(json).unwrap() else { panic!("not a status") };
        assert!(status.lost.contains(3) && status.lost.len() == 1 && !status.holding);
        assert_eq!((status.open_alerts, status.hold_by), (0, OperatorName::default()));
        let v2 = br#"{"header":{"robot":0,"seq":1,"t":0.5,"sent_ns":0},"robot_count":3,
            "received":10,"gaps":0,"lost_mask":[4,0,0,0],"start_ns":0,"open_alerts":1,
            "holding":true,"hold_by":"ana"}"#;
        let err = decode(v2).unwrap_err().to_string();
        assert!(err.contains("open_alerts"), "{err}");
    }

    #[test]
    fn alert_updates_before_the_handback_read_as_they_are_and_refuse_it() {
        let mut alert = AlertUpdate::default();
        alert.id.robot = 2;
        alert.retract = RetractCode::Superseded;
        let json = serde_json::to_value(alert).unwrap();
        let bytes = serde_json::to_vec(&json).unwrap();
        let Payload::Alert(back) = decoder("swarm.AlertUpdate.v4").unwrap()(&bytes).unwrap() else {
            panic!("v4 is no alert")
        };
        assert_eq!(serde_json::to_value(back).unwrap(), json);
        let mut handed_back = json.clone();
        handed_back["retract"] = serde_json::to_value(RetractCode::HandedBack).unwrap();
        let bytes = serde_json::to_vec(&handed_back).unwrap();
        for name in ["swarm.AlertUpdate.v4", "swarm.AlertUpdate.v3", "swarm.AlertUpdate.v1"] {
            let err = decoder(name).unwrap()(&bytes).unwrap_err();
            assert!(err.to_string().contains("HandedBack is newer than"), "{name}: {err}");
        }
    }

    #[test]
    fn alerts_and_replies_before_shards_read_as_the_whole_station_s() {
        let mut alert = AlertUpdate::default();
        alert.id.robot = 2;
        let mut reply = ActionReply::default();
        reply.alert.robot = 2;
        let (alert_json, reply_json) =
            (serde_json::to_value(alert).unwrap(), serde_json::to_value(reply).unwrap());
        let mut old_alert = alert_json.clone();
        old_alert["id"].as_object_mut().unwrap().remove("shard");
        let mut old_reply = reply_json.clone();
        old_reply["alert"].as_object_mut().unwrap().remove("shard");
        let bytes = |v: &Value| serde_json::to_vec(v).unwrap();
        // Compared as JSON: the defaults hold NaN, which equals nothing.
        for name in ["swarm.AlertUpdate.v3", "swarm.AlertUpdate.v2"] {
            let Payload::Alert(back) = decoder(name).unwrap()(&bytes(&old_alert)).unwrap() else {
                panic!("{name} is no alert")
            };
            assert_eq!(serde_json::to_value(back).unwrap(), alert_json, "{name}");
        }
        for name in ["swarm.ActionReply.v2", "swarm.ActionReply.v1"] {
            let Payload::Reply(back) = decoder(name).unwrap()(&bytes(&old_reply)).unwrap() else {
                panic!("{name} is no reply")
            };
            assert_eq!(serde_json::to_value(back).unwrap(), reply_json, "{name}");
        }
        let mut sharded = alert_json.clone();
        sharded["id"]["shard"] = 2.into();
        let err = decoder("swarm.AlertUpdate.v3").unwrap()(&bytes(&sharded)).unwrap_err();
        assert!(err.to_string().contains("newer than swarm.AlertUpdate.v3"), "{err}");
        let mut sharded = reply_json.clone();
        sharded["alert"]["shard"] = 1.into();
        assert!(decoder("swarm.ActionReply.v1").unwrap()(&bytes(&sharded)).is_err());
    }

    #[test]
    fn v3_statuses_read_their_256_robot_mask_as_the_lost_set() {
        let json = br#"{"header":{"robot":0,"seq":4,"t":2.5,"sent_ns":0},"robot_count":256,
            "received":10,"gaps":0,"lost_mask":[5,0,0,9223372036854775808],"start_ns":0,
            "open_alerts":1,"holding":true,"hold_by":"ana"}"#;
        for name in ["swarm.StationStatus.v3", "swarm.StationStatus.v2"] {
            let decode = decoder(name).unwrap();
            let Payload::Status(status) = decode(json).unwrap() else { panic!("not a status") };
            assert_eq!(status.lost.iter().collect::<Vec<_>>(), [1, 3, 256], "{name}");
            assert_eq!(
                (status.open_alerts, status.holding, status.hold_by.as_str()),
                (1, true, "ana")
            );
            let v4 = serde_json::to_vec(&status).unwrap();
            let err = decode(&v4).unwrap_err().to_string();
            assert!(err.contains("`lost`"), "{name}: {err}");
            let Payload::Status(back) = decoder(StationStatus::TYPE_NAME).unwrap()(&v4).unwrap()
            else {
                panic!("not a status")
            };
            assert_eq!(back, status);
        }
        let five_words = br#"{"lost_mask":[0,0,0,0,1]}"#;
        assert!(decoder("swarm.StationStatus.v3").unwrap()(five_words).is_err());
    }

    #[test]
    fn v2_decisions_read_without_a_forecast() {
        let json = br#"{"header":{"robot":2,"seq":7,"t":6.2,"sent_ns":0},"sample_seq":620,
            "decision_info":1.5,"threshold":1.77,"hddm_firing":false,"baseline_firing":false,
            "episode":0,"episode_open":false}"#;
        for name in ["swarm.DecisionState.v2", "swarm.DecisionState.v1"] {
            let decode = decoder(name).unwrap();
            let Payload::Decision(d) = decode(json).unwrap() else { panic!("not a decision") };
            assert_eq!((d.sample_seq, d.decision_info), (620, 1.5));
            assert!(d.forecast_t.is_nan() && d.p_within_5s.is_nan() && d.eta_p90_s.is_nan());
            let v3 = DecisionState { p_within_5s: 0.4, ..d };
            let err = decode(&serde_json::to_vec(&v3).unwrap()).unwrap_err().to_string();
            assert!(err.contains("forecast_t"), "{err}");
        }
    }

    #[test]
    fn older_requests_and_alerts_read_without_the_forecast() {
        let raise = InterventionRequest { p_within_5s: f64::NAN, ..Default::default() };
        let mut json = serde_json::to_value(raise).unwrap();
        json.as_object_mut().unwrap().remove("p_within_5s");
        for name in ["swarm.InterventionRequest.v2", "swarm.InterventionRequest.v1"] {
            let decode = decoder(name).unwrap();
            let Payload::Request(r) = decode(json.to_string().as_bytes()).unwrap() else {
                panic!("not a request")
            };
            assert!(r.action == RequestAction::Raise && r.p_within_5s.is_nan());
            let mut forecast = json.clone();
            forecast["action"] = serde_json::to_value(RequestAction::Forecast).unwrap();
            let err = decode(forecast.to_string().as_bytes()).unwrap_err().to_string();
            assert!(err.contains("Forecast"), "{name}: {err}");
            let err = decode(&serde_json::to_vec(&raise).unwrap()).unwrap_err().to_string();
            assert!(err.contains("p_within_5s"), "{name}: {err}");
        }
        let alert = AlertUpdate::default();
        for name in ["swarm.AlertUpdate.v2", "swarm.AlertUpdate.v1"] {
            let decode = decoder(name).unwrap();
            assert!(matches!(decode(&serde_json::to_vec(&alert).unwrap()), Ok(Payload::Alert(_))));
            let info = AlertUpdate { cause: AlertCause::Forecast, ..alert };
            let err = decode(&serde_json::to_vec(&info).unwrap()).unwrap_err().to_string();
            assert!(err.contains("Forecast"), "{name}: {err}");
        }
    }

    #[test]
    fn v3_decisions_read_without_a_sideways_offset() {
        let v3 =
            DecisionState { p_within_5s: 0.4, sideways_offset: f64::NAN, ..Default::default() };
        let mut json: serde_json::Value = serde_json::to_value(v3).unwrap();
        json.as_object_mut().unwrap().remove("sideways_offset");
        let decode = decoder("swarm.DecisionState.v3").unwrap();
        let Payload::Decision(d) = decode(json.to_string().as_bytes()).unwrap() else {
            panic!("not a decision")
        };
        assert_eq!(d.p_within_5s, 0.4);
        assert!(d.sideways_offset.is_nan());
        let v4 = DecisionState { sideways_offset: -0.3, ..d };
        let err = decode(&serde_json::to_vec(&v4).unwrap()).unwrap_err().to_string();
        assert!(err.contains("sideways_offset"), "{err}");
        let Payload::Decision(d) =
            decoder(DecisionState::TYPE_NAME).unwrap()(&serde_json::to_vec(&v4).unwrap()).unwrap()
        else {
            panic!("not a decision")
        };
        assert_eq!(d.sideways_offset, -0.3);
    }

    #[test]
    fn wire_schema_names_are_recognised() {
        assert!(is_wire_schema("swarm.RobotState.v1") && is_wire_schema("swarm.RobotState.v12"));
        for other in ["foxglove.SceneUpdate", "swarm.RobotState", "swarm..v1", "swarm.A.B.v1"] {
            assert!(!is_wire_schema(other), "{other}");
        }
        assert!(decoder("swarm.RobotState.v9").is_none());
        assert!(reads("RobotState", "swarm.RobotState.v1"));
        assert!(!reads("RobotState", "swarm.RobotState.v9"));
        assert!(!reads("RobotState", "swarm.StationStatus.v1"));
        assert!(!reads("OperatorAction", "swarm.OperatorAction.v1"), "never recorded");
    }
}
