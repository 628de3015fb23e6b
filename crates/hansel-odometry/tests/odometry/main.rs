//! The integration tests of hansel-odometry, in one binary (one link instead of one per file).

mod ap3p;
mod common;
mod corrupt_frames;
mod euroc_pair;
mod evo_fixture;
mod no_allocation;
mod no_update;
mod relocalise;
mod sim_drift;
mod tick_sequence;

// Counts each test thread's own allocations (the `no_allocation` tests).
#[global_allocator]
static ALLOC: hansel_test_support::alloc::CountingAllocator =
    hansel_test_support::alloc::CountingAllocator;
