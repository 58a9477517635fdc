//! From run-time facts to compile-time code: the joint count n to the
//! const-generic N = 1 … 7 instance (the instruction set is
//! [`crate::isa::Isa`]'s).

/// `with_joints!(n, N => expr)` evaluates `expr` with a `const N: usize`
/// equal to n (1 … 7), `None` for any other n.
macro_rules! with_joints {
    ($n:expr, $N:ident => $body:expr) => {
        match $n {
            1 => Some({
                const $N: usize = 1;
                $body
            }),
            2 => Some({
                const $N: usize = 2;
                $body
            }),
            3 => Some({
                const $N: usize = 3;
                $body
            }),
            4 => Some({
                const $N: usize = 4;
                $body
            }),
            5 => Some({
                const $N: usize = 5;
                $body
            }),
            6 => Some({
                const $N: usize = 6;
                $body
            }),
            7 => Some({
                const $N: usize = 7;
                $body
            }),
            _ => None,
        }
    };
}
pub(crate) use with_joints;
