//! Joint loops unrolled at compile time: `for_joints!(N, i => { … })` runs
//! the block for i = 0, 1, …, N−1 and `for_joints_rev!` for i = N−1 … 0,
//! each copy with i a constant (N ≤ 7 being a const generic, the copies past
//! N vanish). With every index a constant the compiler keeps each joint's
//! quantities in registers or fixed stack slots instead of indexed arrays,
//! which is most of the kernel's speed.

macro_rules! for_joints {
    ($n:expr, $i:ident => $body:block) => {{
        #[allow(clippy::reversed_empty_ranges, unused_comparisons, unused_assignments)]
        {
            if 0 < $n {
                let $i: usize = 0;
                $body
            }
            if 1 < $n {
                let $i: usize = 1;
                $body
            }
            if 2 < $n {
                let $i: usize = 2;
                $body
            }
            if 3 < $n {
                let $i: usize = 3;
                $body
            }
            if 4 < $n {
                let $i: usize = 4;
                $body
            }
            if 5 < $n {
                let $i: usize = 5;
                $body
            }
            if 6 < $n {
                let $i: usize = 6;
                $body
            }
        }
    }};
}

macro_rules! for_joints_rev {
    ($n:expr, $i:ident => $body:block) => {{
        #[allow(clippy::reversed_empty_ranges, unused_comparisons, unused_assignments)]
        {
            if 6 < $n {
                let $i: usize = 6;
                $body
            }
            if 5 < $n {
                let $i: usize = 5;
                $body
            }
            if 4 < $n {
                let $i: usize = 4;
                $body
            }
            if 3 < $n {
                let $i: usize = 3;
                $body
            }
            if 2 < $n {
                let $i: usize = 2;
                $body
            }
            if 1 < $n {
                let $i: usize = 1;
                $body
            }
            if 0 < $n {
                let $i: usize = 0;
                $body
            }
        }
    }};
}

pub(crate) use {for_joints, for_joints_rev};

// The copies are only correct while no chain has more joints than copies.
const _: () = assert_unrolled(super::spec::MAX_JOINTS);

/// Stops at compile time an instance with more joints than `for_joints!`
/// has copies (where an array filled by it would be left partly unwritten).
pub(crate) const fn assert_unrolled(n: usize) {
    assert!(n <= 7, "for_joints! covers at most 7 joints");
}

/// `[T; N]` from entries all of which the caller wrote: arrays the kernel
/// fills entry by entry start uninitialised instead of zeroed (the zeroing
/// was a memset every step, one LLVM does not drop when separate stores
/// cover it).
///
/// # Safety
/// Every entry of `entries` must have been written.
#[inline(always)]
pub(crate) unsafe fn assume_init<T, const N: usize>(entries: [std::mem::MaybeUninit<T>; N]) -> [T; N] {
    // SAFETY: `MaybeUninit<T>` has T's layout, and the caller wrote every entry.
    unsafe { (&raw const entries).cast::<[T; N]>().read() }
}

/// [`assume_init`] of an N × N array.
///
/// # Safety
/// Every entry of `entries` must have been written.
#[inline(always)]
pub(crate) unsafe fn assume_init_square<T, const N: usize>(entries: [[std::mem::MaybeUninit<T>; N]; N]) -> [[T; N]; N] {
    // SAFETY: as in `assume_init`, row by row.
    unsafe { (&raw const entries).cast::<[[T; N]; N]>().read() }
}
