//! The integration tests of hansel-perception, in one binary (one link instead of one per file).

mod acquisition;
mod bad_input;
mod common;
mod no_allocation;
mod opencv_parity;
mod sim_accuracy;
mod tick_sequence;
mod unseen_lines;

// Counts each test thread's own allocations (the `no_allocation` tests).
#[global_allocator]
static ALLOC: hansel_test_support::alloc::CountingAllocator =
    hansel_test_support::alloc::CountingAllocator;
