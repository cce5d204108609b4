//! Any bytes, decoded as every message kind without checking the tag (so that the body decoders
//! are reached): an error value, or a message that encodes back to exactly those bytes but the
//! tag (the encoding is canonical). A panic or an abort is a finding.
#![no_main]

use explore::codec::{
    ExplorerTick, MapSnapshot, NodeReport, Seal, StartSignal, TAG_LEN, TrialSpec, Verify, WireMessage, decode,
    encode_with_header,
};
use explore::message::{
    Decision, Goal, MapUpdate, Odometry, PoseEstimate, Scan, TrialStatus, TruePose, VelocityCommand,
};
use libfuzzer_sys::fuzz_target;

fn check<M: WireMessage>(data: &[u8]) {
    if let Ok((header, message)) = decode::<M>(data, None, Verify::Unchecked) {
        let again = encode_with_header(&message, header, Seal::Unsealed).expect("a decoded message encodes");
        let n = data.len() - TAG_LEN;
        assert_eq!(again[..n], data[..n], "{} decoded from bytes it does not encode to", M::KIND.as_str());
    }
}

/// `check` for every kind.
macro_rules! check_all {
    ($data:expr; $($kind:ty),*) => {$(check::<$kind>($data);)*};
}

fuzz_target!(|data: &[u8]| {
    check_all!(data; TruePose, Odometry, Scan, PoseEstimate, MapUpdate, ExplorerTick, Goal, VelocityCommand,
        TrialStatus, TrialSpec, StartSignal, NodeReport, MapSnapshot, Decision);
});
