//! Joint loops, in the two shapes of the kernel's instances.
//!
//! `for_joints!(N, n, i => { … })` runs the block for i = 0, 1, …, n−1 and
//! `for_joints_rev!` for i = n−1 … 0. In an instance of a fixed joint count
//! (N ≤ 7, the hot path, n = N) the loop is unrolled at compile time, each
//! copy with i a constant (the copies past N vanish): with every index a
//! constant the compiler keeps each joint's quantities in registers or
//! fixed stack slots instead of indexed arrays, which is most of the
//! kernel's speed. In the one plain instance ([`ANY`] slots, of which the
//! model's first n are used) it is an ordinary loop: one copy of the code
//! for every joint count, for the one-lane path. Both run the same
//! operations in the same order, so both give the same bits.

/// The joint-count parameter of the one plain instance: N = 8 slots, of
/// which a chain of n ≤ 7 joints uses the first n (`LaneModel::count`).
pub const ANY: usize = crate::spec::MAX_JOINTS + 1;

macro_rules! for_joints {
    (@unrolled $n:expr, $i:ident => $body:block) => {{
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
    ($n:expr, $count:expr, $i:ident => $body:block) => {{
        if $n == $crate::unroll::ANY {
            // Indexed, as the unrolled copies are.
            #[allow(clippy::needless_range_loop)]
            for $i in 0..$count $body
        } else {
            $crate::unroll::for_joints!(@unrolled $n, $i => $body)
        }
    }};
}

macro_rules! for_joints_rev {
    (@unrolled $n:expr, $i:ident => $body:block) => {{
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
    ($n:expr, $count:expr, $i:ident => $body:block) => {{
        if $n == $crate::unroll::ANY {
            #[allow(clippy::needless_range_loop)]
            for $i in (0..$count).rev() $body
        } else {
            $crate::unroll::for_joints_rev!(@unrolled $n, $i => $body)
        }
    }};
}

pub(crate) use {for_joints, for_joints_rev};

// The copies are only correct while no chain has more joints than copies.
const _: () = assert_unrolled(crate::spec::MAX_JOINTS);

/// Stops at compile time an instance with more joints than `for_joints!`
/// has copies (where an array filled by it would be left partly unwritten).
/// The plain instance ([`ANY`]) starts its arrays zeroed ([`slots`]).
pub(crate) const fn assert_unrolled(n: usize) {
    assert!(n <= 7 || n == ANY, "for_joints! covers at most 7 joints");
}

/// N slots an instance fills entry by entry: uninitialised where the
/// unrolled loop writes all N (the zeroing was a memset every step, one
/// LLVM does not drop when separate stores cover it), `zero` in the plain
/// instance, whose loop writes only the chain's n.
#[inline(always)]
pub(crate) fn slots<T: Copy, const N: usize>(zero: T) -> [std::mem::MaybeUninit<T>; N] {
    if N == ANY {
        [std::mem::MaybeUninit::new(zero); N]
    } else {
        [const { std::mem::MaybeUninit::uninit() }; N]
    }
}

/// [`slots`] of an N × N array.
#[inline(always)]
pub(crate) fn square_slots<T: Copy, const N: usize>(zero: T) -> [[std::mem::MaybeUninit<T>; N]; N] {
    if N == ANY {
        [[std::mem::MaybeUninit::new(zero); N]; N]
    } else {
        [const { [const { std::mem::MaybeUninit::uninit() }; N] }; N]
    }
}

/// `[T; N]` from entries all of which the caller wrote (or [`slots`]
/// initialised).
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
