//! The export's memory does not grow with its output: a counting allocator
//! measures the peak heap of one heavily balanced export.
//!
//! The only test in its binary, so no other test allocates meanwhile.
// A `GlobalAlloc` is `unsafe` to implement; this one forwards every call to
// `System` unchanged and only counts bytes, in this test binary alone.
#![allow(unsafe_code)]
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::data;
use ego_data::{Balance, ExportFormat, NoProgress, PosesConfig, build_poses, export};

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call goes to `System` with the caller's arguments; the
// counters are atomics and never affect what is returned.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded as is.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded as is.
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: forwarded as is.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
            let now = LIVE.fetch_add(new_size, Ordering::Relaxed) + new_size;
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

#[test]
fn regression_a_balanced_export_streams_its_records() {
    // Every record was held in memory (and the whole text again): 5 GB at
    // 1,213 samples with balance copies 1000.
    let root = tempfile::tempdir().unwrap();
    let ds = root.path().join("ds");
    let c = PosesConfig::new(
        data("poses/turn_then_forward.tum"),
        data("poses/frames"),
        data("poses/annotations.json"),
    );
    build_poses(&ds, &c, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    let balance = Balance {
        turn_factor: 1000.0,
        nla_factor: 1000.0,
    };
    for (format, name) in [
        (ExportFormat::MsSwift, "x.jsonl"),
        (ExportFormat::LlamaFactory, "x.json"),
    ] {
        let out = root.path().join(name);
        PEAK.store(LIVE.load(Ordering::Relaxed), Ordering::Relaxed);
        let before = LIVE.load(Ordering::Relaxed);
        let s = export(&ds, &out, format, &balance).unwrap();
        let peak = PEAK.load(Ordering::Relaxed) - before;
        let size = std::fs::metadata(&out).unwrap().len();
        assert_eq!(s.records, 2001);
        assert!(size > 2_000_000, "{name}: {size} bytes");
        // one shard, one record and the write buffer; the output is ten times more
        eprintln!("{name}: peak heap {peak} bytes for {size} written");
        assert!(
            peak < 200_000,
            "{name}: peak heap {peak} bytes for {size} written"
        );
    }
}
