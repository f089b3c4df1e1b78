//! Every inbound message type of lunar-targetd, decoded from arbitrary bytes: no panic, and
//! whatever decodes re-encodes to the same bytes and can be validated.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lunar_proto::{CancelRequestMsg, ClockTickMsg, NavStateMsg, TargetRequestMsg, Validate, decode, encode};

fn check<T: serde::Serialize + serde::de::DeserializeOwned>(data: &[u8]) -> Option<T> {
    let value = decode::<T>(data).ok()?;
    assert_eq!(encode(&value).expect("re-encodes"), data, "decode then encode is the identity");
    Some(value)
}

fuzz_target!(|data: &[u8]| {
    if let Some(TargetRequestMsg::V1(r)) = check::<TargetRequestMsg>(data) {
        let _ = r.validate();
    }
    if let Some(NavStateMsg::V1(n)) = check::<NavStateMsg>(data) {
        let _ = n.validate();
    }
    if let Some(CancelRequestMsg::V1(c)) = check::<CancelRequestMsg>(data) {
        let _ = c.validate();
    }
    if let Some(ClockTickMsg::V1(t)) = check::<ClockTickMsg>(data) {
        let _ = t.validate();
    }
});
