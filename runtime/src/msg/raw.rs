//! Shared memory holds bytes, not Rust values: [`Raw<T>`] is what travels
//! through iceoryx2, and a received one becomes a `T` only once every
//! one-byte field whose type has byte patterns that are no value (an enum,
//! a `bool`) holds a valid byte. Reading a `bool` that is 2 or a
//! `#[repr(u8)]` enum byte no variant has is undefined behaviour in Rust,
//! so a forged sample must be refused before it is a `T`.
//!
//! Guarantees:
//!
//! * A `Raw<T>` has the size, alignment and iceoryx2 type name of `T`, so
//!   it opens the same service as a `T` of any other process.
//! * [`Raw::read`] copies the sample out of shared memory and checks the
//!   copy, so a writer that changes the bytes after the check cannot make
//!   the value it returns invalid.
//! * No reference to a `T` is made from bytes that were not checked, except
//!   by [`Raw::as_any_bytes`] for a type with nothing to check (every byte
//!   pattern is a value).
//! * Floats and integers accept every bit pattern; their bounds are the
//!   receivers' ([`crate::bounds`]).
//!
//! ```
//! use swarm_runtime::msg::{CommandAction, InterventionCommand, Raw};
//!
//! let cmd = InterventionCommand { action: CommandAction::Hold, ..Default::default() };
//! assert_eq!(Raw::new(cmd).read().unwrap().action, CommandAction::Hold);
//! ```

use std::fmt;
use std::mem::{MaybeUninit, offset_of};

use iceoryx2::prelude::ZeroCopySend;

use super::{
    AckOutcome, ActionCode, ActionReply, AlertCause, AlertStateCode, AlertUpdate, ChangeCode,
    CommandAck, CommandAction, DecisionState, HumanTaskStatus, InterventionCommand,
    InterventionRequest, OperatorAction, ProcessChange, ProcessEvent, RefusalCode, RequestAction,
    ResponseCode, RetractCode, RobotState, RoleCode, StationStatus, Tier,
};

/// A one-byte wire type, and which of its 256 byte patterns are values.
pub trait WireByte {
    /// Whether `byte` is a value of the type.
    fn valid(byte: u8) -> bool;
}

impl WireByte for bool {
    fn valid(byte: u8) -> bool {
        byte <= 1
    }
}

/// A byte no variant of a wire enum has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("byte {value} is no {type_name}")]
pub struct UnknownVariant {
    /// The enum's versioned type name.
    pub type_name: &'static str,
    /// The byte.
    pub value: u8,
}

/// One checked field of a wire type: its name, offset and check.
#[derive(Debug, Clone, Copy)]
pub struct ByteField {
    /// The field's name.
    pub name: &'static str,
    /// Its offset in the type (bytes).
    pub offset: usize,
    /// Whether a byte is a value of its type.
    pub valid: fn(u8) -> bool,
}

/// A received sample whose field `field` holds a byte that is no value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("field `{field}` holds byte {value}, which is no value of its type")]
pub struct InvalidByte {
    /// The field.
    pub field: &'static str,
    /// The byte it held.
    pub value: u8,
}

/// A wire type and its fields with byte patterns that are no value.
///
/// # Safety
///
/// `BYTE_FIELDS` lists every field of `Self`, nested ones included, whose
/// type has byte patterns that are no value; each is one byte wide at its
/// offset and its check accepts exactly the values. Every other byte of
/// `Self` (integers, floats, byte arrays, padding) may hold anything.
#[allow(unsafe_code)]
pub unsafe trait ByteChecked: Copy {
    /// The fields to check.
    const BYTE_FIELDS: &'static [ByteField];
}

/// The bytes of a `T` in shared memory: a `T` once checked.
#[repr(transparent)]
pub struct Raw<T>(MaybeUninit<T>);

impl<T: ByteChecked> Raw<T> {
    /// A valid `T`, to send.
    pub fn new(value: T) -> Self {
        Self(MaybeUninit::new(value))
    }

    /// The bytes another process wrote for a `T` (as many as a `T` has;
    /// `None` for any other length), unchecked until [`Raw::read`]: what
    /// tests and fuzzers hand a receiver.
    ///
    /// ```
    /// use swarm_runtime::msg::{InterventionCommand, Raw};
    ///
    /// let forged = vec![7u8; size_of::<InterventionCommand>()];
    /// assert!(Raw::<InterventionCommand>::from_bytes(&forged).unwrap().read().is_err());
    /// assert!(Raw::<InterventionCommand>::from_bytes(&forged[1..]).is_none());
    /// ```
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != size_of::<T>() {
            return None;
        }
        let mut raw = MaybeUninit::<T>::uninit();
        // SAFETY: `bytes` holds exactly `size_of::<T>()` bytes and a
        // `MaybeUninit<T>` may hold any bytes; nothing reads them as a `T`
        // before `read` checks them.
        #[allow(unsafe_code)]
        unsafe {
            std::ptr::copy_nonoverlapping(
                bytes.as_ptr(),
                raw.as_mut_ptr().cast::<u8>(),
                bytes.len(),
            );
        }
        Some(Self(raw))
    }

    /// A copy of the sample, if every checked byte holds a value.
    pub fn read(&self) -> Result<T, InvalidByte> {
        let copy = self.0;
        let base = copy.as_ptr().cast::<u8>();
        for field in T::BYTE_FIELDS {
            // SAFETY: `offset` lies within `T` (it is an `offset_of!` of
            // `T`) and the byte is a field's, not padding, so it was
            // written (shared memory is never uninitialised to the reader).
            #[allow(unsafe_code)]
            let value = unsafe { base.add(field.offset).read() };
            if !(field.valid)(value) {
                return Err(InvalidByte { field: field.name, value });
            }
        }
        // SAFETY: every field with byte patterns that are no value holds a
        // value (`ByteChecked`'s contract); every other byte may hold anything.
        #[allow(unsafe_code)]
        Ok(unsafe { copy.assume_init() })
    }

    /// The sample in place, without a copy, if `T` has nothing to check
    /// (every byte pattern is a `T`, e.g. the benchmarks' payloads);
    /// `None` otherwise.
    pub fn as_any_bytes(&self) -> Option<&T> {
        // SAFETY: with no field to check, every byte pattern is a `T`.
        #[allow(unsafe_code)]
        T::BYTE_FIELDS.is_empty().then(|| unsafe { self.0.assume_init_ref() })
    }

    /// The `T` this holds, to edit before sending.
    ///
    /// # Safety
    ///
    /// `self` holds a valid `T` (made by [`Raw::new`] or initialised in
    /// place).
    #[allow(unsafe_code)]
    pub(crate) unsafe fn assume_init_mut(&mut self) -> &mut T {
        // SAFETY: the caller's promise.
        unsafe { self.0.assume_init_mut() }
    }
}

impl<T> fmt::Debug for Raw<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Raw<{}>", std::any::type_name::<T>())
    }
}

// SAFETY: `Raw<T>` is `T`'s bytes (`repr(transparent)` over
// `MaybeUninit<T>`), so it is self-contained exactly when `T` is, and it
// gives iceoryx2 `T`'s type name, size and alignment.
#[allow(unsafe_code)]
unsafe impl<T: ZeroCopySend> ZeroCopySend for Raw<T> {
    unsafe fn type_name() -> &'static str {
        // SAFETY: forwards `T`'s name, which `T`'s impl vouches for.
        unsafe { <T as ZeroCopySend>::type_name() }
    }
}

/// Lists the checked fields of each wire type.
macro_rules! byte_checked {
    ($($ty:ty { $($field:ident: $fty:ty),* $(,)? }),* $(,)?) => {$(
        // SAFETY: the fields listed are those of `$ty` whose type has byte
        // patterns that are no value (a test below checks the list against
        // the type's schema); each is a one-byte enum or `bool`.
        #[allow(unsafe_code)]
        unsafe impl ByteChecked for $ty {
            const BYTE_FIELDS: &'static [ByteField] = &[$(ByteField {
                name: stringify!($field),
                offset: offset_of!($ty, $field),
                valid: <$fty as WireByte>::valid,
            }),*];
        }
    )*};
}

byte_checked! {
    RobotState { human: HumanTaskStatus, goal_reached: bool, holding: bool },
    InterventionRequest { action: RequestAction },
    DecisionState { hddm_firing: bool, baseline_firing: bool, episode_open: bool },
    InterventionCommand { action: CommandAction },
    CommandAck { outcome: AckOutcome },
    StationStatus { holding: bool },
    AlertUpdate {
        change: ChangeCode,
        tier: Tier,
        cause: AlertCause,
        escalated: bool,
        state: AlertStateCode,
        response: ResponseCode,
        retract: RetractCode,
    },
    OperatorAction { action: ActionCode, response: ResponseCode },
    ActionReply { action: ActionCode, response: ResponseCode, accepted: bool, refusal: RefusalCode },
    ProcessEvent { role: RoleCode, change: ProcessChange },
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeSet;

    use schemars::JsonSchema;
    use serde_json::Value;

    use super::*;

    /// Whether the schema `s` (resolved in `defs`) is a bool or an enum.
    fn one_byte(s: &Value, defs: &Value) -> bool {
        let s = resolve(s, defs);
        s["type"] == "boolean" || s.get("enum").is_some() || s.get("oneOf").is_some()
    }

    fn resolve<'a>(s: &'a Value, defs: &'a Value) -> &'a Value {
        match s["$ref"].as_str().and_then(|r| r.strip_prefix("#/$defs/")) {
            Some(name) => &defs[name],
            None => s,
        }
    }

    /// The names of the properties of `s` that are bools or enums, and
    /// whether a nested object holds one.
    fn one_byte_fields(s: &Value, defs: &Value) -> (BTreeSet<String>, bool) {
        let mut top = BTreeSet::new();
        let mut nested = false;
        for (name, p) in s["properties"].as_object().unwrap() {
            if one_byte(p, defs) {
                top.insert(name.clone());
            } else if resolve(p, defs).get("properties").is_some() {
                let (inner, deeper) = one_byte_fields(resolve(p, defs), defs);
                nested |= deeper || !inner.is_empty();
            }
        }
        (top, nested)
    }

    fn listed_exactly<T: ByteChecked + JsonSchema>() {
        let schema = serde_json::to_value(schemars::schema_for!(T)).unwrap();
        let (fields, nested) = one_byte_fields(&schema, &schema["$defs"]);
        let listed: BTreeSet<String> = T::BYTE_FIELDS.iter().map(|f| f.name.into()).collect();
        let name = std::any::type_name::<T>();
        assert_eq!(listed, fields, "{name}: the checked fields are not its bools and enums");
        assert!(!nested, "{name}: a nested struct holds a bool or an enum; list it");
    }

    #[test]
    fn every_bool_and_enum_of_every_wire_type_is_checked() {
        listed_exactly::<RobotState>();
        listed_exactly::<InterventionRequest>();
        listed_exactly::<DecisionState>();
        listed_exactly::<InterventionCommand>();
        listed_exactly::<CommandAck>();
        listed_exactly::<StationStatus>();
        listed_exactly::<AlertUpdate>();
        listed_exactly::<OperatorAction>();
        listed_exactly::<ActionReply>();
    }

    /// `value` with the byte at `offset` set to `byte`, as a forger would.
    fn forged<T: ByteChecked>(value: T, offset: usize, byte: u8) -> Raw<T> {
        let mut raw = Raw::new(value);
        // SAFETY: `offset` lies within `T`; the result is only ever `read`.
        #[allow(unsafe_code)]
        unsafe {
            std::ptr::from_mut(&mut raw).cast::<u8>().add(offset).write(byte);
        }
        raw
    }

    #[test]
    fn a_byte_no_value_has_is_refused_naming_the_field() {
        let cmd = InterventionCommand { command_id: 4, ..Default::default() };
        let at = offset_of!(InterventionCommand, action);
        let e = forged(cmd, at, 7).read().unwrap_err();
        assert_eq!(e, InvalidByte { field: "action", value: 7 });
        assert_eq!(e.to_string(), "field `action` holds byte 7, which is no value of its type");
        assert_eq!(forged(cmd, at, 3).read().unwrap().action, CommandAction::Hold);
        let state = RobotState {
            header: Default::default(),
            position: [0.0; 2],
            velocity: [0.0; 2],
            human: HumanTaskStatus::Idle,
            goal_reached: false,
            holding: false,
            command_id: 0,
            human_since: f64::NAN,
        };
        let e = forged(state, offset_of!(RobotState, holding), 2).read().unwrap_err();
        assert_eq!(e, InvalidByte { field: "holding", value: 2 });
        let e = forged(state, offset_of!(RobotState, human), 5).read().unwrap_err();
        assert_eq!(e, InvalidByte { field: "human", value: 5 });
        assert!(Raw::new(state).as_any_bytes().is_none(), "a RobotState has bytes to check");
    }

    #[test]
    fn every_byte_of_an_enum_is_a_variant_or_refused() {
        let variants = (0..=255u8).filter(|&b| CommandAction::try_from(b).is_ok()).count();
        assert_eq!(variants, 5);
        assert_eq!(CommandAction::try_from(4), Ok(CommandAction::Release));
        let e = CommandAction::try_from(5).unwrap_err();
        assert_eq!(e.to_string(), "byte 5 is no swarm.CommandAction.v2");
        assert!(bool::valid(1) && !bool::valid(2));
    }
}
