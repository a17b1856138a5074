//! A warmed-up re-plan allocates nothing: counted by a global allocator.

#![allow(clippy::unwrap_used)]

use sidestep_geometry::Path;
use sidestep_graph::scenes::{Layout, scene};
use sidestep_graph::{PlannerKind, PlannerSettings};
use std::alloc::{GlobalAlloc, Layout as MemLayout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator, only counting calls.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: MemLayout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: MemLayout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn warm_replanning_does_not_allocate() {
    let scenes: Vec<_> = (0..8).map(|s| scene(Layout::Paper, 8, s)).collect();
    for kind in PlannerKind::ALL {
        let settings = PlannerSettings {
            sides: 10,
            turn_weight: 0.3,
            robot_radius: 0.3,
            hysteresis: 0.0,
        };
        let mut p = kind.build(settings).unwrap();
        let mut path = Path::default();
        // Warm up on every scene twice (buffers reach their high-water mark).
        for _ in 0..2 {
            for (o, q) in &scenes {
                let _ = p.plan_into(o, q, &mut path);
            }
        }
        let before = ALLOCS.load(Ordering::Relaxed);
        for (o, q) in &scenes {
            let _ = p.plan_into(o, q, &mut path);
        }
        let after = ALLOCS.load(Ordering::Relaxed);
        assert_eq!(
            after - before,
            0,
            "{kind} allocated {} times",
            after - before
        );
        // The counter does count: a fresh path buffer is one allocation at least.
        let _ = p.plan(&scenes[0].0, &scenes[0].1);
        assert!(ALLOCS.load(Ordering::Relaxed) > after);
    }
}
