//! Bad messages give a typed error naming the type and field, never a panic: truncated, oversized,
//! wrong-fingerprint, inconsistent-length and bad-string input, for every generated decoder.

use parsurg::bus::msg::{golden, ClockAck, JointState};
use parsurg::bus::{registry, DecodeError, EncodeError, LcmMessage, TypeInfo};
use proptest::prelude::*;

fn every_type() -> Vec<&'static TypeInfo> {
    registry::all().iter().chain(golden::REGISTRY).collect()
}

#[test]
fn every_truncation_of_every_sample_is_an_error() {
    for t in every_type() {
        let bytes = (t.sample)();
        for len in 0..bytes.len() {
            match (t.decode_json)(&bytes[..len]) {
                Err(DecodeError::Truncated { .. }) | Err(DecodeError::BadLength { .. }) => {}
                other => panic!(
                    "{} cut to {len} of {} bytes gave {other:?}",
                    t.type_name,
                    bytes.len()
                ),
            }
        }
        assert!((t.decode_json)(&bytes).is_ok(), "{}", t.type_name);
    }
}

#[test]
fn trailing_bytes_are_oversized() {
    for t in every_type() {
        let mut bytes = (t.sample)();
        bytes.extend_from_slice(&[0, 0, 0]);
        let err = (t.decode_json)(&bytes).unwrap_err();
        assert_eq!(
            err,
            DecodeError::Oversized {
                type_name: t.type_name,
                trailing: 3
            }
        );
    }
}

#[test]
fn another_types_fingerprint_names_both() {
    let ack = ClockAck::default().encode();
    let err = JointState::decode(&ack).unwrap_err();
    assert_eq!(
        err,
        DecodeError::WrongFingerprint {
            type_name: "parsurg.joint_state_t",
            expected: JointState::fingerprint(),
            found: ClockAck::fingerprint(),
        }
    );
    assert!(err
        .to_string()
        .contains(&format!("{:#018x}", ClockAck::fingerprint())));
}

/// A joint state with 2 joints; the length field sits after the fingerprint and utime.
fn joint_state_with_length(len: i32) -> Vec<u8> {
    let msg = JointState {
        utime: 5,
        num_joints: 2,
        name: vec!["outer_yaw".into(), "outer_pitch".into()],
        position: vec![0.1, 0.2],
        velocity: vec![0.0, 0.0],
        effort: vec![0.0, 0.0],
    };
    let mut bytes = msg.encode();
    bytes[16..20].copy_from_slice(&len.to_be_bytes());
    bytes
}

#[test]
fn lengths_beyond_the_message_or_negative_name_the_field() {
    for (len, reason) in [
        (1_000_000, "more elements"),
        (-1, "negative"),
        (i32::MAX, "more elements"),
    ] {
        match JointState::decode(&joint_state_with_length(len)) {
            Err(DecodeError::BadLength {
                field,
                length,
                reason: r,
                ..
            }) => {
                assert_eq!(field, "name");
                assert_eq!(length, i64::from(len));
                assert!(r.contains(reason), "{r}");
            }
            other => panic!("length {len}: {other:?}"),
        }
    }
    // A length that fits the bytes but disagrees with them: the decoder runs out, or has bytes left.
    assert!(matches!(
        JointState::decode(&joint_state_with_length(3)),
        Err(DecodeError::Truncated { .. } | DecodeError::BadLength { .. })
    ));
    assert!(matches!(
        JointState::decode(&joint_state_with_length(1)),
        Err(DecodeError::Oversized { .. } | DecodeError::BadLength { .. })
    ));
}

#[test]
fn strings_must_be_terminated_ascii() {
    let ack = ClockAck {
        utime: 1,
        tick: 2,
        peer: "exec".into(),
        run_id: 3,
        ..ClockAck::default()
    };
    let good = ack.encode();
    // `peer` is the fourth field: 8 (fingerprint) + 3 × 8 (utime, tick, run_id) bytes in, then its
    // length (4 bytes) and "exec" with its NUL.
    let length_at = 8 + 3 * 8;
    let nul = length_at + 4 + "exec".len();
    assert_eq!(good[nul], 0);
    let mut unterminated = good.clone();
    unterminated[nul] = b'x';
    assert!(matches!(
        ClockAck::decode(&unterminated),
        Err(DecodeError::UnterminatedString { field, .. }) if field == "peer"
    ));
    let mut non_ascii = good.clone();
    non_ascii[nul - 2] = 0xc3;
    assert!(matches!(
        ClockAck::decode(&non_ascii),
        Err(DecodeError::NonAsciiString { field, offset: 2, byte: 0xc3, .. }) if field == "peer"
    ));
    let mut zero_len = good[..length_at].to_vec();
    zero_len.extend_from_slice(&0_i32.to_be_bytes());
    assert!(matches!(
        ClockAck::decode(&zero_len),
        Err(DecodeError::BadLength { length: 0, .. })
    ));
}

#[test]
fn nested_errors_name_the_path() {
    let msg = golden::golden::Nested::default();
    let mut bytes = msg.encode();
    // `origin.frame` is the first string: 8 (fingerprint) + 4 (count) + 24 (xyz) bytes in.
    bytes[36..40].copy_from_slice(&(-5_i32).to_be_bytes());
    match golden::golden::Nested::decode(&bytes) {
        Err(DecodeError::BadLength { field, .. }) => assert_eq!(field, "origin.frame"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn inconsistent_messages_are_not_encoded() {
    let msg = JointState {
        num_joints: 3,
        name: vec!["a".into(); 3],
        position: vec![0.0; 2],
        velocity: vec![0.0; 3],
        effort: vec![0.0; 3],
        ..JointState::default()
    };
    assert_eq!(
        msg.try_encode().unwrap_err(),
        EncodeError::LengthMismatch {
            field: "position".into(),
            length_field: "num_joints",
            expected: 3,
            actual: 2
        }
    );
    let bad = ClockAck {
        peer: "n\u{e9}e".into(),
        ..ClockAck::default()
    };
    assert!(matches!(
        bad.try_encode(),
        Err(EncodeError::BadString { offset: 1, .. })
    ));
}

fn fingerprinted(t: &TypeInfo, body: &[u8]) -> Vec<u8> {
    let mut bytes = t.fingerprint.to_be_bytes().to_vec();
    bytes.extend_from_slice(body);
    bytes
}

/// Decoding never panics; what decodes re-encodes to a message that decodes to the same value.
fn check_no_panic(t: &TypeInfo, bytes: &[u8]) -> Result<(), TestCaseError> {
    if let Ok(value) = (t.decode_json)(bytes) {
        let again = (t.reencode)(bytes).expect("decoded once, decodes again");
        prop_assert_eq!((t.decode_json)(&again).unwrap(), value, "{}", t.type_name);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 256,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_bodies_never_panic(body in proptest::collection::vec(any::<u8>(), 0..256)) {
        for t in every_type() {
            check_no_panic(t, &fingerprinted(t, &body))?;
            check_no_panic(t, &body)?;
        }
    }

    #[test]
    fn mutated_samples_never_panic(
        flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..4),
        cut in any::<prop::sample::Index>(),
        cut_it in any::<bool>(),
    ) {
        for t in every_type() {
            let mut bytes = (t.sample)();
            let body_len = bytes.len() - 8;
            for (at, value) in flips.iter().filter(|_| body_len > 0) {
                bytes[8 + at.index(body_len)] = *value;
            }
            if cut_it {
                bytes.truncate(cut.index(bytes.len() + 1));
            }
            check_no_panic(t, &bytes)?;
        }
    }
}

#[test]
fn rows_that_encode_to_nothing_cannot_force_huge_allocations() {
    use golden::golden::{Empties, Grid};
    let grid = |rows: i32, cols: i32| {
        let mut bytes = Grid::FINGERPRINT.to_be_bytes().to_vec();
        bytes.extend_from_slice(&rows.to_be_bytes());
        bytes.extend_from_slice(&cols.to_be_bytes());
        bytes
    };
    assert!(matches!(
        Grid::decode(&grid(i32::MAX, 0)),
        Err(DecodeError::BadLength { field, .. }) if field == "cells"
    ));
    assert_eq!(Grid::decode(&grid(1000, 0)).unwrap().cells.len(), 1000);
    let empties = |n: i32| {
        let mut bytes = Empties::FINGERPRINT.to_be_bytes().to_vec();
        bytes.extend_from_slice(&n.to_be_bytes());
        bytes
    };
    assert!(matches!(
        Empties::decode(&empties(1_000_000_000)),
        Err(DecodeError::BadLength { field, .. }) if field == "items"
    ));
    assert_eq!(Empties::decode(&empties(3)).unwrap().items.len(), 3);
}
