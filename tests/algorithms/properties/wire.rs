//! The experiment's messages (supervisor ↔ workers) in the codec's framing: every kind
//! round-trips arbitrary values; any bytes behind a valid header decode to an error or to a
//! message that encodes back to exactly those bytes; a message of one kind is refused as every
//! other kind.

use super::runner;
use explore::codec::{CodecError, HEADER_LEN, Header, SCHEMA_VERSION, TAG_LEN};
use explore::experiment_remote::wire::{
    self, ExperimentOffer, LeaseGrant, LeaseReply, LeaseRequest, ReportedOutcome, ResultReply, ResultReport,
    TrialFile, WireMessage,
};
use proptest::collection::vec;
use proptest::prelude::*;

fn f64_bits() -> impl Strategy<Value = f64> {
    any::<u64>().prop_map(f64::from_bits)
}

fn offer() -> impl Strategy<Value = ExperimentOffer> {
    (any::<String>(), "[0-9a-f]{64}", vec(any::<u8>(), 0..64), any::<u64>(), f64_bits()).prop_map(
        |(name, sha256, file_bytes, trials, time_limit_s)| ExperimentOffer {
            name,
            sha256,
            file_bytes,
            trials,
            time_limit_s,
        },
    )
}

fn lease_reply() -> impl Strategy<Value = LeaseReply> {
    prop_oneof![
        (any::<u64>(), any::<u64>(), any::<String>(), any::<u32>(), f64_bits()).prop_map(
            |(lease_id, index, key, attempt, time_limit_s)| LeaseReply::Granted(LeaseGrant {
                lease_id,
                index,
                key,
                attempt,
                time_limit_s,
            })
        ),
        any::<u64>().prop_map(|retry_after_ms| LeaseReply::Wait { retry_after_ms }),
        Just(LeaseReply::Done),
        any::<String>().prop_map(|reason| LeaseReply::Refused { reason }),
    ]
}

fn result_report() -> impl Strategy<Value = ResultReport> {
    let outcome = prop_oneof![
        any::<String>().prop_map(|result_json| ReportedOutcome::Finished { result_json }),
        any::<String>().prop_map(|reason| ReportedOutcome::Failed { reason }),
    ];
    let files = vec(
        (any::<String>(), vec(any::<u8>(), 0..32)).prop_map(|(name, bytes)| TrialFile { name, bytes }),
        0..3,
    );
    (any::<u64>(), any::<String>(), any::<u64>(), any::<u32>(), outcome, files).prop_map(
        |(lease_id, worker, index, attempt, outcome, files)| ResultReport {
            lease_id,
            worker,
            index,
            attempt,
            outcome,
            files,
        },
    )
}

fn result_reply() -> impl Strategy<Value = ResultReply> {
    prop_oneof![
        Just(ResultReply::Accepted),
        any::<String>().prop_map(|reason| ResultReply::Rejected { reason })
    ]
}

/// Decoding `bytes` as `M`: an error, or a message that encodes back to exactly `bytes`.
fn canonical_or_error<M: WireMessage>(bytes: &[u8]) -> Result<(), TestCaseError> {
    if let Ok(message) = wire::decode::<M>(bytes) {
        prop_assert_eq!(
            &wire::encode(&message)[..],
            bytes,
            "{} decoded from bytes it does not encode to",
            M::KIND.as_str()
        );
    }
    Ok(())
}

/// Every kind but `M` refuses `M`'s bytes, naming the kind.
fn other_kinds_refuse<M: WireMessage>(bytes: &[u8]) -> Result<(), TestCaseError> {
    fn refuses<T: WireMessage>(bytes: &[u8], own: explore::codec::MessageKind) -> Result<(), TestCaseError> {
        if T::KIND != own {
            let error = wire::decode::<T>(bytes).err();
            let expected = CodecError::WrongKind { expected: T::KIND.as_str(), found: own.as_str() };
            prop_assert_eq!(error, Some(expected));
        }
        Ok(())
    }
    refuses::<ExperimentOffer>(bytes, M::KIND)?;
    refuses::<LeaseRequest>(bytes, M::KIND)?;
    refuses::<LeaseReply>(bytes, M::KIND)?;
    refuses::<ResultReport>(bytes, M::KIND)?;
    refuses::<ResultReply>(bytes, M::KIND)
}

fn round_trip<M: WireMessage + PartialEq + std::fmt::Debug>(message: &M) -> Result<(), TestCaseError> {
    let bytes = wire::encode(message);
    let back: M = wire::decode(&bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
    // Bit for bit, NaN payloads included: compared by re-encoding.
    prop_assert_eq!(&wire::encode(&back), &bytes);
    other_kinds_refuse::<M>(&bytes)
}

/// `bytes` mutated by `edits` in the body only: never inside the 32-byte header or the tag (the
/// codec's tests cover those; the tag is not checked, as these messages are not sealed).
fn mutate(mut bytes: Vec<u8>, edits: &[(prop::sample::Index, u8, u8)]) -> Vec<u8> {
    for (at, byte, how) in edits {
        let body_end = bytes.len().saturating_sub(TAG_LEN).max(HEADER_LEN);
        let i = HEADER_LEN + at.index(body_end - HEADER_LEN + 1);
        match how {
            0 if i < body_end => bytes[i] ^= byte | 1,
            // Cut the body short, keeping the tag.
            1 => {
                let tag = bytes.split_off(body_end);
                bytes.truncate(i);
                bytes.extend_from_slice(&tag);
            }
            2 if i + 8 <= body_end => {
                bytes[i..i + 8].copy_from_slice(&u64::from(*byte).rotate_right(3).to_le_bytes())
            }
            _ => bytes.insert(i, *byte),
        }
    }
    bytes
}

fn edits() -> impl Strategy<Value = Vec<(prop::sample::Index, u8, u8)>> {
    vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..4), 1..4)
}

proptest! {
    #![proptest_config(runner(256))]

    #[test]
    fn every_kind_round_trips_and_other_kinds_refuse_it(
        o in offer(), worker in any::<String>(), l in lease_reply(), r in result_report(), y in result_reply()
    ) {
        round_trip(&o)?;
        round_trip(&LeaseRequest { worker })?;
        round_trip(&l)?;
        round_trip(&r)?;
        round_trip(&y)?;
    }

    #[test]
    fn mutated_bodies_decode_to_an_error_or_a_canonical_message(
        o in offer(), l in lease_reply(), r in result_report(), y in result_reply(), edits in edits()
    ) {
        canonical_or_error::<ExperimentOffer>(&mutate(wire::encode(&o), &edits))?;
        canonical_or_error::<LeaseReply>(&mutate(wire::encode(&l), &edits))?;
        canonical_or_error::<ResultReport>(&mutate(wire::encode(&r), &edits))?;
        canonical_or_error::<ResultReply>(&mutate(wire::encode(&y), &edits))?;
    }

    #[test]
    fn random_bodies_behind_every_header_decode_to_an_error_or_a_canonical_message(body in vec(any::<u8>(), 0..96)) {
        fn behind<M: WireMessage>(body: &[u8]) -> Vec<u8> {
            let header = Header { schema_version: SCHEMA_VERSION, kind: M::KIND, run_id: 0, tick: 0, sent_unix_ns: 0 };
            let mut bytes = header.to_bytes().to_vec();
            bytes.extend_from_slice(body);
            bytes.extend_from_slice(&[0; TAG_LEN]);
            bytes
        }
        canonical_or_error::<ExperimentOffer>(&behind::<ExperimentOffer>(&body))?;
        canonical_or_error::<LeaseRequest>(&behind::<LeaseRequest>(&body))?;
        canonical_or_error::<LeaseReply>(&behind::<LeaseReply>(&body))?;
        canonical_or_error::<ResultReport>(&behind::<ResultReport>(&body))?;
        canonical_or_error::<ResultReply>(&behind::<ResultReply>(&body))?;
    }

    #[test]
    fn another_version_or_no_magic_is_refused_naming_it(y in result_reply(), version in any::<u16>(), junk in any::<[u8; 4]>()) {
        let mut bytes = wire::encode(&y);
        if version != SCHEMA_VERSION {
            bytes[4..6].copy_from_slice(&version.to_le_bytes());
            let error = wire::decode::<ResultReply>(&bytes).unwrap_err().to_string();
            prop_assert!(error.contains(&format!("version {version}")), "{}", error);
        }
        let mut bytes = wire::encode(&y);
        if junk != explore::codec::MAGIC {
            bytes[..4].copy_from_slice(&junk);
            prop_assert_eq!(wire::decode::<ResultReply>(&bytes).unwrap_err(), CodecError::BadMagic);
        }
    }
}
