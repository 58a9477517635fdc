//! Hostile input at every decoder of what crosses a process boundary (issue
//! 19, item 3): random bytes into the wire decoders of the pool's messages,
//! corrupted problem messages built from real problems, and random text
//! into the problem reader, the endpoint, key, pool-name, design,
//! credentials and TLS-folder readers. Nothing may panic; a decoder either
//! refuses or gives a value whose accessors stay within their arrays, a
//! valid message of the wrong length is refused, and a valid message comes
//! back as it was sent.
//!
//! Each property runs a fixed number of cases from a fixed seed, so CI runs
//! the same cases every time and the whole file takes about a second in
//! release (`cargo test --release -p robopt-protocol --features transport
//! --test hostile_wire`; the workspace run enables `transport` through the
//! coordinator).

use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngSeed};
use robopt_protocol::{Design, Problem};

/// The budget of one property: `cases` cases from a fixed seed, no
/// regression files written, a bounded shrink on failure.
fn budget(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x1903),
        max_shrink_iters: 4096,
        ..ProptestConfig::default()
    }
}

/// Pieces of text hostile to a reader of TOML numbers and names.
#[rustfmt::skip]
const TOML_TOKENS: &[&str] = &[
    "[task]", "[bounds]", "[tolerance]", "[disturbance]", "[simulation]", "[robust]", "[arm]", "[[arm.link]]",
    "kind = \"dh\"", "duration", "dt", "l1", "m", "a", "bounds", "tolerance", "torque_sigma", "estimator", "samples",
    " = ", "=", "\n", "[", "]", "{", "}", ",", "\"", "'", "#", ".", "-", "+", "0", "1", "0.5", "-1.0", "1e308",
    "1e-320", "nan", "inf", "-inf", "true", "9223372036854775807", "99999999999999999999", "\"mc\"", "\"sobol\"",
    "é", "\u{0}", "\t", "\r\n",
    "[control]", "kind = \"pd\"", "kp", "kd", "torque_limit", "value", "settle", "error", "integrator", "substeps",
    "\"rk4\"", "\"path-rms\"", "\"open-loop\"",
];

/// Pieces of `--design` text.
const DESIGN_TOKENS: &[&str] = &[
    "0.4", ",", ", ", "-2", "0", "NaN", "inf", "-inf", "1e308", "1e-320", "x", " ", "2", "+1", "é",
];

fn toml_like_text() -> impl Strategy<Value = String> {
    prop::collection::vec(prop::sample::select(TOML_TOKENS), 0..60).prop_map(|tokens| tokens.concat())
}

proptest! {
    #![proptest_config(budget(512))]

    /// Random text is a problem only if it validates, and one that does
    /// reads back from the text it is written as (what the wire relies on).
    #[test]
    fn random_text_is_refused_or_a_valid_problem_that_round_trips(
        text in prop_oneof![
            toml_like_text(),
            prop::collection::vec(any::<u8>(), 0..400).prop_map(|b| String::from_utf8_lossy(&b).into_owned()),
        ]
    ) {
        if let Ok(problem) = Problem::from_toml(&text) {
            prop_assert!(problem.validate().is_ok(), "{text:?} gave an invalid problem");
            let again = Problem::from_toml(&problem.to_toml());
            prop_assert_eq!(again.ok(), Some(problem), "{:?}", text);
        }
    }

    /// `--design`: four positive finite numbers, or an error naming the flag.
    #[test]
    fn a_design_text_is_four_positive_numbers_or_an_error_naming_the_flag(
        tokens in prop::collection::vec(
            prop::sample::select(DESIGN_TOKENS),
            0..12,
        )
    ) {
        let text = tokens.concat();
        match Design::parse(&text, "--design") {
            Ok(design) => {
                prop_assert!(design.to_array().iter().all(|v| v.is_finite() && *v > 0.0), "{text:?}: {design:?}");
                let again = design.to_array().map(|v| format!("{v:?}")).join(",");
                prop_assert_eq!(Design::parse(&again, "--design").ok(), Some(design));
            }
            Err(e) => prop_assert!(e.to_string().contains("--design"), "{text:?}: {e}"),
        }
    }
}

#[cfg(feature = "transport")]
mod wire {
    use std::mem::{offset_of, size_of};

    use proptest::prelude::*;
    use robopt_protocol::messages::{
        problem_digest, ControlKind, HelloKind, PoolControl, ProblemMessage, ResultItem, ResultMessage, WorkItem,
        WorkMessage, WorkerHello, MAX_BATCH_ITEMS, MAX_DESIGN, MAX_PROBLEM_BYTES, RUNS_PER_ITEM,
    };
    use robopt_protocol::remote::{
        batch_bytes, batch_from_bytes, bytes_of, control_from_bytes, from_bytes, hello_from_bytes, keys, Batch,
        Credentials, Endpoint, TlsFiles,
    };
    use robopt_protocol::services::{PoolName, MAX_POOL_NAME};
    use robopt_protocol::{paper, Problem};

    use super::budget;

    /// Every problem the repository ships: the built-in cases, the default, and
    /// the example files (planar and DH), with the text each was read from.
    fn real_problems() -> &'static [(String, Problem)] {
        static PROBLEMS: std::sync::OnceLock<Vec<(String, Problem)>> = std::sync::OnceLock::new();
        PROBLEMS.get_or_init(read_real_problems)
    }

    fn read_real_problems() -> Vec<(String, Problem)> {
        let mut problems: Vec<(String, Problem)> = paper::case_names()
            .into_iter()
            .map(|name| {
                let problem = paper::case(&name).expect("a built-in case");
                (format!("paper:{name}"), problem)
            })
            .collect();
        problems.push(("default".to_string(), Problem::default()));
        let examples = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples");
        let mut files: Vec<_> = std::fs::read_dir(&examples)
            .expect("the examples folder")
            .map(|entry| entry.expect("an example").path())
            .filter(|path| path.extension().is_some_and(|e| e == "toml"))
            .collect();
        files.sort();
        assert!(files.len() >= 5, "examples in {}", examples.display());
        for path in files {
            let problem = Problem::from_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            problems.push((path.display().to_string(), problem));
        }
        problems
    }

    const WORK_HEADER: usize = <WorkMessage as Batch>::HEADER;
    const RESULT_HEADER: usize = <ResultMessage as Batch>::HEADER;

    /// Lengths a decoder must tell apart: every message's size and its
    /// neighbours, every batch length for 0 to 33 items and its neighbours.
    fn lengths_of_interest() -> Vec<usize> {
        let mut lengths = vec![0, 1, 4, 8, 16];
        for size in [
            size_of::<WorkerHello>(),
            size_of::<PoolControl>(),
            size_of::<WorkItem>(),
            size_of::<ResultItem>(),
            size_of::<WorkMessage>(),
            size_of::<ResultMessage>(),
            size_of::<ProblemMessage>(),
        ] {
            lengths.extend([size - 1, size, size + 1]);
        }
        for n in 0..=MAX_BATCH_ITEMS + 1 {
            for at in [
                WORK_HEADER + n * size_of::<WorkItem>(),
                RESULT_HEADER + n * size_of::<ResultItem>(),
            ] {
                lengths.extend([at - 1, at, at + 1]);
            }
        }
        lengths
    }

    /// Random bytes of a length of interest (or any length up to a problem
    /// message and a bit), the count field of one batch type set, when
    /// `count_fits`, to what the length holds, so the accepting path is
    /// reached too.
    fn hostile_bytes() -> impl Strategy<Value = Vec<u8>> {
        let length = prop_oneof![
            3 => prop::sample::select(lengths_of_interest()),
            1 => 0..size_of::<ProblemMessage>() + 64,
        ];
        (length, any::<bool>(), any::<bool>())
            .prop_flat_map(|(n, count_fits, work)| {
                (prop::collection::vec(any::<u8>(), n), Just(count_fits), Just(work))
            })
            .prop_map(|(mut bytes, count_fits, work)| {
                let (header, item, at) = if work {
                    (WORK_HEADER, size_of::<WorkItem>(), offset_of!(WorkMessage, count))
                } else {
                    (RESULT_HEADER, size_of::<ResultItem>(), offset_of!(ResultMessage, count))
                };
                if count_fits && bytes.len() >= header {
                    let count = ((bytes.len() - header) / item) as u32;
                    bytes[at..at + 4].copy_from_slice(&count.to_le_bytes());
                }
                bytes
            })
    }

    fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
        bytes.get(at..at + 4).map(|b| u32::from_le_bytes(b.try_into().unwrap()))
    }

    /// A fixed-size decoder takes exactly its size and gives back its bytes.
    fn check_fixed<T: bytemuck::Pod>(bytes: &[u8]) -> Result<Option<T>, TestCaseError> {
        let decoded = from_bytes::<T>(bytes);
        prop_assert_eq!(
            decoded.is_some(),
            bytes.len() == size_of::<T>(),
            "{} bytes",
            bytes.len()
        );
        if let Some(message) = &decoded {
            prop_assert_eq!(bytes_of(message), bytes);
        }
        Ok(decoded)
    }

    /// What a batch decoder must accept: the header and whole items, as many
    /// as the count field states, at most [`MAX_BATCH_ITEMS`].
    fn batch_fits(bytes: &[u8], header: usize, item: usize, count_at: usize) -> bool {
        bytes.len() >= header
            && (bytes.len() - header).is_multiple_of(item)
            && (bytes.len() - header) / item <= MAX_BATCH_ITEMS
            && u32_at(bytes, count_at) == Some(((bytes.len() - header) / item) as u32)
    }

    fn check_work_items(items: &[WorkItem]) -> Result<(), TestCaseError> {
        for item in items {
            prop_assert!(item.design().len() <= MAX_DESIGN);
            prop_assert_eq!(item.design().len(), (item.design_len as usize).min(MAX_DESIGN));
        }
        Ok(())
    }

    fn check_result_items(items: &[ResultItem]) -> Result<(), TestCaseError> {
        for item in items {
            prop_assert_eq!(item.status().is_some(), item.status <= 4, "status {}", item.status);
        }
        Ok(())
    }

    /// A problem message's problem, if any, validates and crosses the wire
    /// again unchanged.
    fn check_problem_of(message: &ProblemMessage) -> Result<Option<Problem>, TestCaseError> {
        let Ok(problem) = message.problem() else {
            return Ok(None);
        };
        prop_assert!(problem.validate().is_ok(), "{problem:?}");
        let again = ProblemMessage::new(message.run_id, &problem).map(|m| m.problem().ok());
        prop_assert_eq!(again, Some(Some(problem.clone())));
        Ok(Some(problem))
    }

    fn any_f64_bits() -> impl Strategy<Value = f64> {
        prop_oneof![any::<f64>(), any::<u64>().prop_map(f64::from_bits)]
    }

    fn work_item() -> impl Strategy<Value = (WorkItem, Vec<f64>)> {
        (
            any::<u64>(),
            prop::collection::vec(any_f64_bits(), 0..=MAX_DESIGN + 4),
            any::<u32>(),
            any::<u32>(),
            any::<u32>(),
        )
            .prop_map(|(id, design, replicate, first_run, run_mask)| {
                let mut item = WorkItem::new(&design, replicate, first_run, run_mask);
                item.item_id = id;
                (item, design)
            })
    }

    fn result_item() -> impl Strategy<Value = ResultItem> {
        (
            any::<u64>(),
            0u32..6,
            any::<u32>(),
            any::<u32>(),
            prop::array::uniform8(any_f64_bits()),
        )
            .prop_map(|(item_id, status, run_mask, first_run, errors_m)| ResultItem {
                item_id,
                status,
                run_mask,
                first_run,
                _reserved: 0,
                errors_m,
            })
    }

    fn hello_kind() -> impl Strategy<Value = HelloKind> {
        prop::sample::select(vec![HelloKind::Hello, HelloKind::Goodbye])
    }

    fn control_kind() -> impl Strategy<Value = ControlKind> {
        prop::sample::select(vec![
            ControlKind::Welcome,
            ControlKind::Refuse,
            ControlKind::Stop,
            ControlKind::RefuseBuild,
        ])
    }

    /// A valid message's bytes with `cut` bytes removed from the end (0:
    /// none) or `extra` appended, when that changes the length.
    fn resized(bytes: &[u8], cut: usize, extra: &[u8]) -> Option<Vec<u8>> {
        let mut out = bytes[..bytes.len().saturating_sub(cut)].to_vec();
        out.extend_from_slice(extra);
        (out.len() != bytes.len()).then_some(out)
    }

    /// How a real problem's message is corrupted.
    #[derive(Debug, Clone)]
    enum Corruption {
        /// Bits of the valid text flipped (byte index, bit); the digest
        /// recomputed over the new text (if it is text) when `fix_digest`.
        FlipBits {
            flips: Vec<(prop::sample::Index, u8)>,
            fix_digest: bool,
        },
        /// One byte of the valid text replaced by another value.
        OneByte { at: prop::sample::Index, xor: u8 },
        /// Another `len`, any u32.
        Len { len: u32, fix_digest: bool },
        /// Another digest.
        Digest(u64),
        /// Random bytes as the text, their own length and digest.
        Text { bytes: Vec<u8>, fix_digest: bool },
        /// A run of the text overwritten by random bytes (same length).
        Splice {
            at: prop::sample::Index,
            bytes: Vec<u8>,
            fix_digest: bool,
        },
    }

    fn corruption() -> impl Strategy<Value = Corruption> {
        prop_oneof![
            (
                prop::collection::vec((any::<prop::sample::Index>(), 0u8..8), 1..6),
                any::<bool>()
            )
                .prop_map(|(flips, fix_digest)| Corruption::FlipBits { flips, fix_digest }),
            (any::<prop::sample::Index>(), 1u8..=255).prop_map(|(at, xor)| Corruption::OneByte { at, xor }),
            (
                prop_oneof![
                    any::<u32>(),
                    0u32..4096,
                    (MAX_PROBLEM_BYTES as u32 - 2)..(MAX_PROBLEM_BYTES as u32 + 2)
                ],
                any::<bool>()
            )
                .prop_map(|(len, fix_digest)| Corruption::Len { len, fix_digest }),
            any::<u64>().prop_map(Corruption::Digest),
            (prop::collection::vec(any::<u8>(), 0..600), any::<bool>())
                .prop_map(|(bytes, fix_digest)| Corruption::Text { bytes, fix_digest }),
            (
                any::<prop::sample::Index>(),
                prop::collection::vec(any::<u8>(), 1..16),
                any::<bool>()
            )
                .prop_map(|(at, bytes, fix_digest)| Corruption::Splice { at, bytes, fix_digest }),
        ]
    }

    /// The digest of a message's valid bytes, when they are text (a peer
    /// may send any).
    fn digest_of_text(message: &ProblemMessage) -> Option<u64> {
        let bytes = &message.text[..(message.len as usize).min(MAX_PROBLEM_BYTES)];
        std::str::from_utf8(bytes).ok().map(problem_digest)
    }

    fn corrupt(message: &mut ProblemMessage, corruption: &Corruption) {
        let len = message.len as usize;
        let fix = |message: &mut ProblemMessage, yes: bool| {
            if let (true, Some(digest)) = (yes, digest_of_text(message)) {
                message.digest = digest;
            }
        };
        match corruption {
            Corruption::FlipBits { flips, fix_digest } => {
                for (at, bit) in flips {
                    message.text[at.index(len)] ^= 1 << bit;
                }
                fix(message, *fix_digest);
            }
            Corruption::OneByte { at, xor } => message.text[at.index(len)] ^= xor,
            Corruption::Len { len, fix_digest } => {
                message.len = *len;
                fix(message, *fix_digest);
            }
            Corruption::Digest(digest) => message.digest = *digest,
            Corruption::Text { bytes, fix_digest } => {
                message.text = [0; MAX_PROBLEM_BYTES];
                message.text[..bytes.len()].copy_from_slice(bytes);
                message.len = bytes.len() as u32;
                fix(message, *fix_digest);
            }
            Corruption::Splice { at, bytes, fix_digest } => {
                let start = at.index(len);
                let end = (start + bytes.len()).min(len);
                message.text[start..end].copy_from_slice(&bytes[..end - start]);
                fix(message, *fix_digest);
            }
        }
    }

    /// Pieces of endpoint text: schemes, hosts, ports and what breaks them.
    #[rustfmt::skip]
    const ENDPOINT_TOKENS: &[&str] = &[
        "tcp/", "tls/", "udp/", "tcp", "/", "[", "]", ":", "::", "::1", "127.0.0.1", "10.0.0.1", "0.0.0.0",
        "localhost", "a", "-", ".", "7447", "0", "65535", "65536", "99999", "+1", "-1", " ", "é", "\u{0}", "%eth0",
        "fe80::1", "::ffff:1.2.3.4", "[::1]", "x",
    ];

    /// Pieces of key expressions.
    #[rustfmt::skip]
    const KEY_TOKENS: &[&str] = &[
        "robopt/", "worker/", "v3/", "results/", "work/", "/", "0", "00000000", "0000000", "0123456789abcdef",
        "ABCDEF", "f", "+", "-", " ", "é", "g", "*",
    ];

    /// Pieces of credentials files.
    const CREDENTIAL_TOKENS: &[&str] = &[
        "alice", "bob", ":", "::", "s3cret", " ", "\t", "\n", "\r\n", "é", "\u{feff}", "#",
    ];

    /// Pieces of PEM files.
    #[rustfmt::skip]
    const PEM_TOKENS: &[&str] = &[
        "-----BEGIN CERTIFICATE-----", "-----BEGIN PRIVATE KEY-----", "-----END CERTIFICATE-----", "-----BEGIN ",
        "MIIB", "\n", " ", "é",
    ];

    /// Pieces of pool names.
    const POOL_NAME_TOKENS: &[&str] = &["a", "Z", "0", "_", "-", ".", "/", " ", "é", "\u{0}", "abcdefgh"];

    fn text_of(tokens: &'static [&'static str], most: usize) -> impl Strategy<Value = String> {
        prop::collection::vec(prop::sample::select(tokens), 0..most).prop_map(|t| t.concat())
    }

    proptest! {
        #![proptest_config(budget(384))]

        /// Every decoder of the pool's wire bytes, on random bytes: refused
        /// unless the length (and for a batch the count) is exactly right,
        /// and then every accessor stays within its array.
        #[test]
        fn random_bytes_never_panic_a_decoder_and_what_decodes_stays_bounded(bytes in hostile_bytes()) {
            let n = bytes.len();

            if let Some(hello) = check_fixed::<WorkerHello>(&bytes)? {
                prop_assert_eq!(hello.kind().is_some(), (1..=2).contains(&hello.kind));
                let _ = (hello.model_build(), hello.items_costed());
            }
            prop_assert_eq!(hello_from_bytes(&bytes).is_some(), n == size_of::<WorkerHello>());

            if let Some(control) = check_fixed::<PoolControl>(&bytes)? {
                prop_assert_eq!(control.kind().is_some(), (1..=4).contains(&control.kind));
                prop_assert!(control.addresses(control.worker_id));
            }
            prop_assert_eq!(control_from_bytes(&bytes).is_some(), n == size_of::<PoolControl>());

            if let Some(item) = check_fixed::<WorkItem>(&bytes)? {
                check_work_items(&[item])?;
            }
            if let Some(item) = check_fixed::<ResultItem>(&bytes)? {
                check_result_items(&[item])?;
            }
            // A whole message, whatever its count says.
            if let Some(work) = check_fixed::<WorkMessage>(&bytes)? {
                prop_assert_eq!(work.items().len(), (work.count as usize).min(MAX_BATCH_ITEMS));
                check_work_items(work.items())?;
            }
            if let Some(results) = check_fixed::<ResultMessage>(&bytes)? {
                prop_assert_eq!(results.items().len(), (results.count as usize).min(MAX_BATCH_ITEMS));
                check_result_items(results.items())?;
            }
            if let Some(problem) = check_fixed::<ProblemMessage>(&bytes)? {
                check_problem_of(&problem)?;
            }

            // Batches cut after their last valid item.
            let work = batch_from_bytes::<WorkMessage>(&bytes);
            let fits = batch_fits(&bytes, WORK_HEADER, size_of::<WorkItem>(), offset_of!(WorkMessage, count));
            let count = u32_at(&bytes, offset_of!(WorkMessage, count));
            prop_assert_eq!(work.is_some(), fits, "{} bytes, count {:?}", n, count);
            if let Some(work) = work {
                prop_assert_eq!(work.items().len(), work.count as usize);
                prop_assert!(work.items().len() <= MAX_BATCH_ITEMS);
                check_work_items(work.items())?;
                prop_assert_eq!(batch_bytes(&work), &bytes[..]);
            }
            let results = batch_from_bytes::<ResultMessage>(&bytes);
            let fits = batch_fits(&bytes, RESULT_HEADER, size_of::<ResultItem>(), offset_of!(ResultMessage, count));
            let count = u32_at(&bytes, offset_of!(ResultMessage, count));
            prop_assert_eq!(results.is_some(), fits, "{} bytes, count {:?}", n, count);
            if let Some(results) = results {
                prop_assert_eq!(results.items().len(), results.count as usize);
                prop_assert!(results.items().len() <= MAX_BATCH_ITEMS);
                check_result_items(results.items())?;
                prop_assert_eq!(batch_bytes(&results), &bytes[..]);
            }
        }

        /// Work: a design of any length and any bits goes into items, the
        /// items into batches of at most 32; each batch crosses the wire bit
        /// for bit, and the same bytes one longer or shorter are refused.
        #[test]
        fn work_round_trips_and_a_resized_batch_is_refused(
            run_id in any::<u64>(),
            seed in any::<u64>(),
            digest in any::<u64>(),
            items in prop::collection::vec(work_item(), 0..=2 * MAX_BATCH_ITEMS + 1),
            cut in 0usize..64,
            extra in prop::collection::vec(any::<u8>(), 0..64),
        ) {
            for (item, design) in &items {
                let kept = &design[..design.len().min(MAX_DESIGN)];
                let bits = |values: &[f64]| values.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                prop_assert_eq!(bits(item.design()), bits(kept));
            }
            let items: Vec<WorkItem> = items.into_iter().map(|(item, _)| item).collect();
            let mut carried = Vec::new();
            for message in WorkMessage::batches(run_id, seed, digest, &items) {
                prop_assert!(message.items().len() <= MAX_BATCH_ITEMS);
                prop_assert_eq!((message.run_id, message.seed, message.problem_digest), (run_id, seed, digest));
                let bytes = batch_bytes(&message);
                let back = batch_from_bytes::<WorkMessage>(bytes);
                prop_assert_eq!(back.as_ref().map(bytes_of), Some(bytes_of(&message)));
                let whole = from_bytes::<WorkMessage>(bytes_of(&message));
                prop_assert_eq!(whole.as_ref().map(bytes_of), Some(bytes_of(&message)));
                if let Some(wrong) = resized(bytes, cut, &extra) {
                    let refused = batch_from_bytes::<WorkMessage>(&wrong).is_none();
                    prop_assert!(refused, "{} bytes of {}", wrong.len(), bytes.len());
                }
                if let Some(wrong) = resized(bytes_of(&message), cut, &extra) {
                    prop_assert!(from_bytes::<WorkMessage>(&wrong).is_none());
                }
                carried.extend_from_slice(back.as_ref().map_or(&[][..], |m| m.items()));
            }
            let raw = |items: &[WorkItem]| bytemuck::cast_slice::<WorkItem, u8>(items).to_vec();
            prop_assert_eq!(raw(&carried), raw(&items));
        }

        /// Results: any statuses and error bits cross the wire bit for bit;
        /// resized bytes are refused.
        #[test]
        fn results_round_trip_and_resized_results_are_refused(
            run_id in any::<u64>(),
            worker_id in any::<u64>(),
            compute_ns in any::<u64>(),
            items in prop::collection::vec(result_item(), 0..=MAX_BATCH_ITEMS),
            cut in 0usize..64,
            extra in prop::collection::vec(any::<u8>(), 0..64),
        ) {
            let mut message = ResultMessage {
                run_id,
                worker_id,
                count: items.len() as u32,
                _reserved: 0,
                compute_ns,
                items: [ResultItem::EMPTY; MAX_BATCH_ITEMS],
            };
            message.items[..items.len()].copy_from_slice(&items);
            prop_assert_eq!(message.items().len(), items.len());
            prop_assert!(message.items().iter().all(|i| i.errors_m.len() == RUNS_PER_ITEM));
            let bytes = batch_bytes(&message);
            let back = batch_from_bytes::<ResultMessage>(bytes);
            prop_assert_eq!(back.as_ref().map(bytes_of), Some(bytes_of(&message)));
            check_result_items(back.as_ref().map_or(&[][..], |m| m.items()))?;
            if let Some(wrong) = resized(bytes, cut, &extra) {
                prop_assert!(batch_from_bytes::<ResultMessage>(&wrong).is_none());
            }
            if let Some(wrong) = resized(bytes_of(&message), cut, &extra) {
                prop_assert!(from_bytes::<ResultMessage>(&wrong).is_none());
            }
        }

        /// Hello and control keep their kinds across the wire; resized bytes
        /// are refused.
        #[test]
        fn hello_and_control_round_trip_and_resized_ones_are_refused(
            version in any::<u32>(),
            hello_kind in hello_kind(),
            control_kind in control_kind(),
            worker_id in any::<u64>(),
            run_id in any::<u64>(),
            cores in any::<u32>(),
            detail in any::<u64>(),
            cut in 0usize..64,
            extra in prop::collection::vec(any::<u8>(), 0..64),
        ) {
            let hello = WorkerHello::new(version, hello_kind, worker_id, cores, detail);
            let back = hello_from_bytes(bytes_of(&hello));
            prop_assert_eq!(back, Some(hello));
            prop_assert_eq!(back.and_then(|h| h.kind()), Some(hello_kind));
            let control = PoolControl::new(control_kind, worker_id, run_id);
            let back = control_from_bytes(bytes_of(&control));
            prop_assert_eq!(back, Some(control));
            prop_assert_eq!(back.and_then(|c| c.kind()), Some(control_kind));
            if let Some(wrong) = resized(bytes_of(&hello), cut, &extra) {
                prop_assert!(hello_from_bytes(&wrong).is_none());
            }
            if let Some(wrong) = resized(bytes_of(&control), cut, &extra) {
                prop_assert!(control_from_bytes(&wrong).is_none());
            }
        }
    }

    proptest! {
        #![proptest_config(budget(256))]

        /// A real problem's message, corrupted: refused, or a problem that
        /// validates (and crosses the wire again); with the original digest
        /// still matching, the original problem itself. One changed byte is
        /// always caught (FNV-1a's steps are bijections of the state).
        #[test]
        fn a_corrupted_problem_message_is_refused_or_a_valid_problem(
            which in any::<prop::sample::Index>(),
            corruption in corruption(),
        ) {
            let (name, original) = which.get(real_problems());
            let sent = ProblemMessage::new(7, original).expect("a real problem fits a message");
            prop_assert_eq!(from_bytes::<ProblemMessage>(bytes_of(&sent)), Some(sent));
            prop_assert_eq!(sent.problem().ok(), Some(original.clone()), "{}", name);
            prop_assert_eq!(sent.digest, problem_digest(&original.to_toml()));
            let mut message = sent;
            corrupt(&mut message, &corruption);
            let result = message.problem();
            if let Err(e) = &result {
                let text = e.to_string();
                if digest_of_text(&message) != Some(message.digest) {
                    prop_assert!(text.contains("digest") || text.contains("UTF-8"), "{name}: {text}");
                }
            }
            let decoded = check_problem_of(&message)?;
            if message.digest == sent.digest {
                prop_assert!(decoded.is_none() || decoded.as_ref() == Some(original), "{name}: {decoded:?}");
            }
            if let Corruption::OneByte { .. } = corruption {
                prop_assert!(result.is_err(), "{name}: one changed byte went through");
            }
        }

        /// `--listen`/`--connect`: an endpoint that parses prints as text
        /// that parses to it again; a refusal names the flag and the text.
        #[test]
        fn an_endpoint_parses_to_what_it_prints_or_is_refused_naming_flag_and_text(
            text in prop_oneof![
                text_of(ENDPOINT_TOKENS, 8),
                prop::collection::vec(any::<u8>(), 0..40).prop_map(|b| String::from_utf8_lossy(&b).into_owned()),
            ]
        ) {
            match Endpoint::parse(&text, "--connect") {
                Ok(endpoint) => {
                    let _ = endpoint.is_loopback();
                    let again = Endpoint::parse(&endpoint.to_string(), "--connect").ok();
                    prop_assert_eq!(again, Some(endpoint), "{:?}", text);
                }
                Err(e) => {
                    let message = e.to_string();
                    prop_assert!(message.contains("--connect") && message.contains(&format!("{text:?}")), "{message}");
                }
            }
        }

        /// A key expression names a worker only by the 16 hex digits the
        /// keys are made with (either case), or, a known gap, by `+` and 15
        /// digits (`u64::from_str_radix` takes a sign): see
        /// `a_plus_sign_still_names_a_worker`.
        #[test]
        fn a_key_names_a_worker_only_by_its_own_digits(text in text_of(KEY_TOKENS, 12), id in any::<u64>()) {
            if let Some(found) = keys::worker_of(&text) {
                let (_, digits) = text.rsplit_once('/').expect("a key with a worker has a '/'");
                let canonical = digits.eq_ignore_ascii_case(&format!("{found:016x}"));
                let plus = digits.strip_prefix('+').is_some_and(|d| d.eq_ignore_ascii_case(&format!("{found:015x}")));
                prop_assert!(canonical || plus, "{text:?} named {found:x}");
            }
            for key in [keys::worker(id), keys::work(id), keys::problem(id), keys::results(id)] {
                prop_assert_eq!(keys::worker_of(&key), Some(id), "{}", key);
            }
        }

        /// `--pool`: 1 to 18 of `A–Z a–z 0–9 _ -`, or refused.
        #[test]
        fn a_pool_name_is_short_and_plain_or_refused(
            text in prop::collection::vec(prop::sample::select(POOL_NAME_TOKENS), 0..8)
                .prop_map(|t| t.concat())
        ) {
            if let Ok(name) = PoolName::parse(&text) {
                prop_assert_eq!(name.as_str(), text.as_str());
                prop_assert!((1..=MAX_POOL_NAME).contains(&text.len()));
                prop_assert!(text.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-'));
            }
        }

        /// `--credentials`: one `user:password` line, or a refusal naming
        /// the flag and the file and never the password.
        #[test]
        fn a_credentials_file_is_one_user_password_line_or_refused(
            text in prop_oneof![
                text_of(CREDENTIAL_TOKENS, 10).prop_map(String::into_bytes),
                prop::collection::vec(any::<u8>(), 0..40),
            ]
        ) {
            let file = tempfile::NamedTempFile::new().expect("a temporary file");
            std::fs::write(file.path(), &text).expect("written");
            match Credentials::load(file.path(), "--credentials") {
                Ok(credentials) => {
                    let user = credentials.user.as_str();
                    prop_assert!(!user.is_empty() && !user.contains(':') && user.trim() == user, "{user:?}");
                    let text = String::from_utf8(text).expect("a file that loads is text");
                    let line = text.lines().find(|l| !l.trim().is_empty()).expect("one line");
                    let password = &line[user.len() + 1..];
                    prop_assert!(line.starts_with(&format!("{user}:")) && !password.is_empty(), "{line:?}");
                    prop_assert!(text.lines().filter(|l| !l.trim().is_empty()).count() == 1);
                    if password.len() >= 4 && !user.contains(password) {
                        prop_assert!(!format!("{credentials:?}").contains(password), "{credentials:?}");
                    }
                }
                Err(e) => {
                    let message = e.to_string();
                    prop_assert!(message.contains("--credentials"), "{message}");
                    prop_assert!(message.contains(&file.path().display().to_string()), "{message}");
                    prop_assert!(!message.contains("s3cret"), "{message}");
                }
            }
        }

        /// `--tls DIR`: loads only with a PEM certificate as ca.pem and a
        /// certificate and a private key both or neither; a refusal names the
        /// flag.
        #[test]
        fn a_tls_folder_loads_only_with_its_pem_files(
            ca in prop::option::of(text_of(PEM_TOKENS, 5)),
            certificate in prop::option::of(text_of(PEM_TOKENS, 5)),
            key in prop::option::of(text_of(PEM_TOKENS, 5)),
            key_mode in prop::sample::select(vec![0o600u32, 0o644, 0o400]),
            identity_required in any::<bool>(),
        ) {
            use std::os::unix::fs::PermissionsExt;
            let dir = tempfile::tempdir().expect("a temporary folder");
            for (name, text) in [(TlsFiles::CA, &ca), (TlsFiles::CERTIFICATE, &certificate), (TlsFiles::KEY, &key)] {
                if let Some(text) = text {
                    std::fs::write(dir.path().join(name), text).expect("written");
                }
            }
            if key.is_some() {
                let permissions = std::fs::Permissions::from_mode(key_mode);
                std::fs::set_permissions(dir.path().join(TlsFiles::KEY), permissions).expect("chmod");
            }
            match TlsFiles::load(dir.path(), "--tls", identity_required) {
                Ok(tls) => {
                    prop_assert!(ca.as_deref().is_some_and(|t| t.contains("-----BEGIN CERTIFICATE")));
                    prop_assert_eq!(tls.identity.is_some(), certificate.is_some());
                    prop_assert!(tls.identity.is_some() || !identity_required);
                    if tls.identity.is_some() {
                        prop_assert!(key.as_deref().is_some_and(|t| t.contains("-----BEGIN PRIVATE KEY")));
                        prop_assert!(key_mode & 0o077 == 0);
                    }
                }
                Err(e) => prop_assert!(e.to_string().contains("--tls"), "{e}"),
            }
        }
    }

    /// The known gap of `worker_of`: a `+` and 15 hex digits name a worker
    /// (the key of none). When this fails, the gap is closed: drop `plus`
    /// from `a_key_names_a_worker_only_by_its_own_digits`.
    #[test]
    fn a_plus_sign_still_names_a_worker() {
        assert_eq!(keys::worker_of("robopt/worker/+00000000000000a"), Some(10));
    }
}
