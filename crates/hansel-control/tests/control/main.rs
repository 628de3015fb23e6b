//! The integration tests of hansel-control, in one binary (one link instead of one per file).

mod calibration;
mod corner_confirmation;
mod decision;
mod no_allocation;
mod profiles;
mod safety;

// Counts each test thread's own allocations (the `no_allocation` tests).
#[global_allocator]
static ALLOC: hansel_test_support::alloc::CountingAllocator =
    hansel_test_support::alloc::CountingAllocator;
