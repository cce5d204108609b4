//! Decoding never allocates far beyond the input's own size (issue 15): a global allocator
//! records the peak of the bytes held during each decode.
//!
//! * Zenoh payloads and experiment wire messages whose length prefixes were overwritten to claim
//!   up to 2⁶⁴ elements: what remains is serde's cautious preallocation of a sequence (at most
//!   1 MiB each, two nested at most in these messages).
//! * Map images whose headers claim up to 2²⁸ pixels over a few bytes of data.

use explore::codec::{HEADER_LEN, NodeReport, TrialKey, TrialSpec, Verify, WireMessage, decode, encode};
#[cfg(feature = "zenoh")]
use explore::experiment_remote::wire;
use explore::geometry::Pose2;
use explore::message::{MapUpdate, Scan, ScanInsertion};
use explore::world::decode_image;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard};

struct Peak;

static HELD: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is passed on to the system allocator unchanged; the counters only watch.
unsafe impl GlobalAlloc for Peak {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let held = HELD.fetch_add(layout.size(), Ordering::SeqCst) + layout.size();
        PEAK.fetch_max(held, Ordering::SeqCst);
        // SAFETY: the caller's layout, as GlobalAlloc::alloc requires, passed on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let held = HELD.fetch_add(layout.size(), Ordering::SeqCst) + layout.size();
        PEAK.fetch_max(held, Ordering::SeqCst);
        // SAFETY: as alloc.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        HELD.fetch_sub(layout.size(), Ordering::SeqCst);
        // SAFETY: a pointer this allocator (that is, the system's) gave out, with its layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Peak = Peak;

/// Serde preallocates at most 1 MiB per sequence; these messages nest two.
const SEQUENCE_PREALLOCATION_BYTES: usize = 2 << 20;

/// The counters are the process's: the tests of this file take turns, so that one test's
/// allocations are not counted in another's peak.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn one_at_a_time() -> MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The peak of bytes held while `decode` runs, above what was held before.
fn peak_during<T>(decode: impl FnOnce() -> T) -> usize {
    let before = HELD.load(Ordering::SeqCst);
    PEAK.store(before, Ordering::SeqCst);
    let result = decode();
    let peak = PEAK.load(Ordering::SeqCst).saturating_sub(before);
    drop(result);
    peak
}

/// Every 8-byte window after `header_len` overwritten with each length in turn: `decode` stays
/// within twice the input plus the sequence preallocation.
fn check_prefixes<T>(what: &str, valid: &[u8], header_len: usize, decode: impl Fn(&[u8]) -> T) {
    for at in header_len..=valid.len() - 8 {
        for claim in [1u64 << 20, 1 << 27, 1 << 40, u64::MAX] {
            let mut bytes = valid.to_vec();
            bytes[at..at + 8].copy_from_slice(&claim.to_le_bytes());
            let peak = peak_during(|| decode(&bytes));
            let bound = 2 * bytes.len() + SEQUENCE_PREALLOCATION_BYTES;
            assert!(
                peak <= bound,
                "{what}: {peak} bytes held decoding {} bytes with {claim} written at {at} (bound {bound})",
                bytes.len()
            );
        }
    }
}

fn check<M: WireMessage>(message: &M) {
    // Unchecked: a changed byte fails the tag before the body is read, and the body decoder is
    // what is measured here.
    let valid = encode(message, 1, &TrialKey::from_bytes([3; 32])).unwrap();
    check_prefixes(M::KIND.as_str(), &valid, HEADER_LEN, |b| decode::<M>(b, None, Verify::Unchecked));
}

#[cfg(feature = "zenoh")]
fn check_wire<M: wire::WireMessage>(message: &M) {
    check_prefixes(M::KIND.as_str(), &wire::encode(message), HEADER_LEN, wire::decode::<M>);
}

#[test]
fn length_prefixes_that_claim_more_than_the_payload_holds_allocate_nothing_for_it() {
    let _turn = one_at_a_time();
    let scan = Scan {
        tick: 3,
        angle_min_rad: -1.5,
        angle_increment_rad: 0.01,
        range_max_m: 8.0,
        ranges_m: vec![1.0; 20],
    };
    check(&scan);
    check(&MapUpdate {
        tick: 3,
        rebase: vec![],
        insertions: vec![ScanInsertion { sensor_pose_in_map: Pose2::default(), scan: scan.into() }],
        cells: vec![],
    });
    check(&TrialSpec {
        run_id: 1,
        trial: "trial".into(),
        robot: "robot".into(),
        start_pose_in_world: Pose2::default(),
        config_json: "{\"a\":1}".into(),
    });
    check(&NodeReport { node: "slam".into(), ..NodeReport::default() });
}

/// The experiment wire format is part of the Zenoh-only remote workers.
#[cfg(feature = "zenoh")]
#[test]
fn experiment_messages_with_lying_length_prefixes_allocate_nothing_for_them() {
    let _turn = one_at_a_time();
    check_wire(&wire::ExperimentOffer {
        name: "quick".into(),
        sha256: "ab".repeat(32),
        file_bytes: b"name = 'quick'".to_vec(),
        trials: 4,
        time_limit_s: 60.0,
    });
    check_wire(&wire::LeaseReply::Refused { reason: "another experiment".into() });
    check_wire(&wire::ResultReport {
        lease_id: 7,
        worker: "w1".into(),
        index: 3,
        attempt: 1,
        outcome: wire::ReportedOutcome::Finished { result_json: "{}".into() },
        files: vec![wire::TrialFile { name: "trajectory.csv".into(), bytes: vec![1, 2, 3] }],
    });
}

/// CRC-32 (ISO-HDLC, as PNG chunks use), bit by bit.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 { (crc >> 1) ^ 0xedb8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

/// A valid 2 x 2 grey PNG whose header then claims `width` x `height` (CRC fixed up).
fn png_claiming(width: u32, height: u32) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, 2, 2);
        encoder.set_color(png::ColorType::Grayscale);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.write_header().unwrap().write_image_data(&[0, 255, 255, 0]).unwrap();
    }
    // Signature (8), IHDR length (4), "IHDR" (4), width, height, ..., CRC over type and data.
    assert_eq!(&out[12..16], b"IHDR");
    out[16..20].copy_from_slice(&width.to_be_bytes());
    out[20..24].copy_from_slice(&height.to_be_bytes());
    let crc = crc32(&out[12..29]);
    out[29..33].copy_from_slice(&crc.to_be_bytes());
    out
}

#[test]
fn image_headers_that_claim_more_pixels_than_the_file_holds_allocate_nothing_for_them() {
    let _turn = one_at_a_time();
    // The decoders' own buffers (a PNG's inflate window and row buffers) stay below this.
    const DECODER_STATE_BYTES: usize = 256 << 10;
    assert_eq!(decode_image(&png_claiming(2, 2)).unwrap().pixels, vec![0, 255, 255, 0]);
    let mut images: Vec<(String, Vec<u8>)> = Vec::new();
    for (w, h) in [(16_000, 16_000), (1 << 14, 1 << 14), (1 << 28, 1), (3, 1 << 26)] {
        images.push((format!("png {w}x{h}"), png_claiming(w, h)));
        for (magic, body) in [("P5", &b"\0\x01\x02\x03"[..]), ("P2", b"0 1 2 3")] {
            let mut pgm = format!("{magic} {w} {h} 255\n").into_bytes();
            pgm.extend_from_slice(body);
            images.push((format!("{magic} {w}x{h}"), pgm));
        }
        images.push((format!("P5 16-bit {w}x{h}"), format!("P5 {w} {h} 65535\n\0\0").into_bytes()));
    }
    for (what, bytes) in images {
        let peak = peak_during(|| decode_image(&bytes));
        assert!(decode_image(&bytes).is_err(), "{what}: decoded");
        let bound = 2 * bytes.len() + DECODER_STATE_BYTES;
        assert!(peak <= bound, "{what}: {peak} bytes held decoding {} bytes (bound {bound})", bytes.len());
    }
}
