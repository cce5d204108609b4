//! Decoding a payload never allocates far beyond the payload's own size (issue 15): a global
//! allocator records the peak of the bytes held during each decode of payloads whose length
//! prefixes were overwritten to claim up to 2⁶⁴ elements. What remains is serde's cautious
//! preallocation of a sequence (at most 1 MiB each, two nested at most in these messages).

use explore::codec::{HEADER_LEN, NodeReport, TrialSpec, WireMessage, decode, encode};
use explore::geometry::Pose2;
use explore::message::{MapUpdate, Scan, ScanInsertion};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Peak;

static HELD: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Peak {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let held = HELD.fetch_add(layout.size(), Ordering::SeqCst) + layout.size();
        PEAK.fetch_max(held, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let held = HELD.fetch_add(layout.size(), Ordering::SeqCst) + layout.size();
        PEAK.fetch_max(held, Ordering::SeqCst);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        HELD.fetch_sub(layout.size(), Ordering::SeqCst);
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Peak = Peak;

/// Serde preallocates at most 1 MiB per sequence; these messages nest two.
const SEQUENCE_PREALLOCATION_BYTES: usize = 2 << 20;

/// The peak of bytes held while decoding `bytes` as `M`, above what was held before.
fn decode_peak<M: WireMessage>(bytes: &[u8]) -> usize {
    let before = HELD.load(Ordering::SeqCst);
    PEAK.store(before, Ordering::SeqCst);
    let result = decode::<M>(bytes, None);
    let peak = PEAK.load(Ordering::SeqCst) - before;
    drop(result);
    peak
}

/// Every 8-byte window of the body overwritten with each length in turn: decoding stays within
/// twice the payload plus the sequence preallocation.
fn check<M: WireMessage>(message: &M) {
    let valid = encode(message, 1).unwrap();
    for at in HEADER_LEN..=valid.len() - 8 {
        for claim in [1u64 << 20, 1 << 27, 1 << 40, u64::MAX] {
            let mut bytes = valid.clone();
            bytes[at..at + 8].copy_from_slice(&claim.to_le_bytes());
            let peak = decode_peak::<M>(&bytes);
            let bound = 2 * bytes.len() + SEQUENCE_PREALLOCATION_BYTES;
            assert!(
                peak <= bound,
                "{}: {peak} bytes held decoding {} bytes with {claim} written at {at} (bound {bound})",
                M::KIND.as_str(),
                bytes.len()
            );
        }
    }
}

#[test]
fn length_prefixes_that_claim_more_than_the_payload_holds_allocate_nothing_for_it() {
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
        insertions: vec![ScanInsertion { sensor_pose_in_map: Pose2::default(), scan }],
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
