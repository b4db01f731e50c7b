//! Property tests over the bytes of Monte Carlo partial results: every
//! corruption of a valid node (random bit flips, truncations, padding, and
//! re-checksummed edits: NaN or negative moments, wrong lengths, foreign event
//! samples) is refused with an error naming the part, never merged, never a panic.

use std::sync::atomic::{AtomicBool, AtomicUsize};

use rand::rngs::Xoshiro256PlusPlus;
use rand::{Rng, SeedableRng};
use stickslip_core::montecarlo::{monte_carlo_chunks, partial_checksum, CHUNK, PARTIAL_FORMAT_VERSION};
use stickslip_core::*;

fn setup() -> (Params, McOptions, Vec<Vec<u8>>) {
    let p = Params { duration_s: 1.0, ..Params::paper() };
    let o = McOptions {
        n_samples: 3 * CHUNK + 9, // 4 chunks
        seed: 5,
        record_every: 10,
        snapshot_times_s: vec![0.5, 1.0],
        path_window_s: Some((0.8, 1.0)),
        ..McOptions::default()
    };
    let (done, never) = (AtomicUsize::new(0), AtomicBool::new(false));
    let mut parts = vec![];
    for r in [(0, 2), (2, 3), (3, 4)] {
        for n in monte_carlo_chunks(&p, &o, r, &done, &never).unwrap() {
            parts.push(n.to_bytes().unwrap());
        }
    }
    (p, o, parts)
}

fn merge(p: &Params, o: &McOptions, parts: &[Vec<u8>]) -> Result<McResult> {
    let s: Vec<&[u8]> = parts.iter().map(|b| b.as_slice()).collect();
    monte_carlo_merge_bytes(p, o, &s, &AtomicBool::new(false))
}

/// A refusal naming `parts[i]` as an invalid parameter.
fn assert_refused(r: Result<McResult>, i: usize, what: &str) -> String {
    match r {
        Err(Error::InvalidParameter { field, allowed, .. }) => {
            assert_eq!(field, format!("parts[{i}]"), "{what}: {allowed}");
            allowed
        }
        Err(e) => panic!("{what}: another error kind: {e}"),
        Ok(_) => panic!("{what}: merged"),
    }
}

/// The payload's sections in order (the documented format): the 4 fixed words,
/// then each length-prefixed array as its raw bytes (8 per value, 1 per flag).
fn sections(b: &[u8]) -> Vec<Vec<u8>> {
    let mut out = vec![b[32..64].to_vec()];
    let mut pos = 64;
    let word = |pos: usize| u64::from_le_bytes(b[pos..pos + 8].try_into().unwrap()) as usize;
    let mut take = |size: usize, pos: &mut usize| {
        let n = word(*pos);
        out.push(b[*pos + 8..*pos + 8 + n * size].to_vec());
        *pos += 8 + n * size;
    };
    for _ in 0..5 {
        take(8, &mut pos); // q mean, q m2, u mean, u m2, stuck counts
    }
    let ns = word(pos);
    pos += 8;
    for _ in 0..ns {
        take(8, &mut pos);
        take(8, &mut pos);
        take(1, &mut pos);
    }
    for size in [8, 1, 8, 8, 8, 8, 8, 8, 8, 8] {
        // event samples, flags, times, displacements, paths q, u; the axial ROP, WOB, losses, share
        take(size, &mut pos);
    }
    assert_eq!(pos, b.len());
    out
}

/// Bytes from sections (flags are the arrays at the given positions), with a correct checksum.
fn encode(s: &[Vec<u8>]) -> Vec<u8> {
    let ns = (s.len() - 1 - 5 - 10) / 3;
    let flag = |k: usize| (k >= 6 && k < 6 + 3 * ns && (k - 6) % 3 == 2) || k == 6 + 3 * ns + 1;
    let mut payload = s[0].clone();
    for (k, sec) in s.iter().enumerate().skip(1) {
        if k == 6 {
            payload.extend((ns as u64).to_le_bytes());
        }
        let n = if flag(k) { sec.len() } else { sec.len() / 8 };
        payload.extend((n as u64).to_le_bytes());
        payload.extend(sec);
    }
    let mut b = b"SSMCPART".to_vec();
    b.extend(PARTIAL_FORMAT_VERSION.to_le_bytes());
    b.extend((payload.len() as u64).to_le_bytes());
    b.extend(partial_checksum(&payload, &AtomicBool::new(false)).unwrap().to_le_bytes());
    b.extend(payload);
    b
}

#[test]
fn valid_nodes_round_trip_and_merge() {
    let (p, o, parts) = setup();
    let want = format!("{:?}", monte_carlo(&p, &o, &AtomicUsize::new(0), &AtomicBool::new(false)).unwrap());
    for b in &parts {
        assert_eq!(&encode(&sections(b)), b, "the test's reading of the format is the format");
        assert_eq!(&Partial::from_bytes(b).unwrap().to_bytes().unwrap(), b);
    }
    let mut shuffled = parts.clone();
    shuffled.rotate_left(1);
    assert!(format!("{:?}", merge(&p, &o, &shuffled).unwrap()) == want);
}

#[test]
fn random_bit_flips_are_all_refused() {
    let (p, o, parts) = setup();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(300);
    for trial in 0..300 {
        let i = (rng.next_u64() % parts.len() as u64) as usize;
        let mut bad = parts.clone();
        let bit = (rng.next_u64() % (bad[i].len() as u64 * 8)) as usize;
        bad[i][bit / 8] ^= 1 << (bit % 8);
        let why = assert_refused(merge(&p, &o, &bad), i, &format!("flip {trial} of bit {bit}"));
        assert!(!why.is_empty());
    }
}

#[test]
fn truncated_padded_and_foreign_bytes_are_refused() {
    let (p, o, parts) = setup();
    let b = &parts[1];
    for cut in [0, 7, 8, 31, 32, 63, 64, b.len() / 2, b.len() - 1] {
        let mut bad = parts.clone();
        bad[1].truncate(cut);
        assert_refused(merge(&p, &o, &bad), 1, &format!("cut at {cut}"));
    }
    let mut bad = parts.clone();
    bad[1].push(0);
    assert!(assert_refused(merge(&p, &o, &bad), 1, "padded").contains("payload bytes"));
    let mut old = parts.clone();
    old[0][..8].copy_from_slice(b"SSMCPRT1");
    assert!(assert_refused(merge(&p, &o, &old), 0, "version 1").contains("format version 1"));
    let mut future = parts.clone();
    future[2][8..16].copy_from_slice(&(PARTIAL_FORMAT_VERSION + 1).to_le_bytes());
    let next = format!("format version {}", PARTIAL_FORMAT_VERSION + 1);
    assert!(assert_refused(merge(&p, &o, &future), 2, "the next version").contains(&next));
    // version 2 (before the axial statistics were added) is refused by its number
    let mut v2 = parts.clone();
    v2[2][8..16].copy_from_slice(&2u64.to_le_bytes());
    assert!(assert_refused(merge(&p, &o, &v2), 2, "version 2").contains("format version 2"));
}

/// An edit of a node's sections.
type Edit<'a> = Box<dyn Fn(&mut Vec<Vec<u8>>) + 'a>;

#[test]
fn re_checksummed_edits_are_refused_against_the_plan() {
    let (p, o, parts) = setup();
    let base = sections(&parts[1]); // node (0, 2): chunk 2, samples 128..192
    let f64s = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let set_f64 =
        |s: &mut Vec<Vec<u8>>, k: usize, j: usize, x: f64| s[k][8 * j..8 * j + 8].copy_from_slice(&x.to_le_bytes());
    let edits: Vec<(&str, Edit, &str)> = vec![
        ("NaN mean", Box::new(|s| set_f64(s, 1, 3, f64::NAN)), "must be finite"),
        ("infinite m2", Box::new(|s| set_f64(s, 4, 0, f64::INFINITY)), "must be finite"),
        ("negative m2", Box::new(|s| set_f64(s, 2, 5, -1e-3)), ">= 0"),
        ("stuck count above the samples", Box::new(|s| s[5][0..8].copy_from_slice(&1000u64.to_le_bytes())), "stuck"),
        (
            "one record fewer everywhere",
            Box::new(|s| {
                for sec in &mut s[1..=5] {
                    let l = sec.len();
                    sec.truncate(l - 8);
                }
            }),
            "records",
        ),
        (
            "a snapshot dropped",
            Box::new(|s| {
                s.drain(9..12);
            }),
            "snapshots",
        ),
        (
            "a snapshot with a sample fewer",
            Box::new(|s| {
                for k in [6, 7] {
                    let l = s[k].len();
                    s[k].truncate(l - 8);
                }
                s[8].pop();
            }),
            "samples",
        ),
        ("a NaN snapshot", Box::new(|s| set_f64(s, 7, 2, f64::NAN)), "non-finite"),
        ("a NaN kept path", Box::new(|s| set_f64(s, 16, 0, f64::NAN)), "non-finite"),
        (
            "kept paths of another length",
            Box::new(|s| {
                s[16].extend(f64s(&[0.0]));
                s[17].extend(f64s(&[0.0]));
            }),
            "kept path",
        ),
    ];
    for (what, edit, expect) in edits {
        let mut s = base.clone();
        edit(&mut s);
        let mut bad = parts.clone();
        bad[1] = encode(&s);
        let why = assert_refused(merge(&p, &o, &bad), 1, what);
        assert!(why.contains(expect), "{what}: {why}");
    }
    // events: an event of a sample outside the node, and a sample count that does not fit u32
    let n_events = base[12].len() / 8;
    assert!(n_events > 0, "the node has events to edit");
    for (what, sample, expect) in
        [("a foreign sample", 3u64, "outside the node"), ("a huge sample", 1 << 40, "out of range")]
    {
        let mut s = base.clone();
        s[12][0..8].copy_from_slice(&sample.to_le_bytes());
        let mut bad = parts.clone();
        bad[1] = encode(&s);
        let why = assert_refused(merge(&p, &o, &bad), 1, what);
        assert!(why.contains(expect), "{what}: {why}");
    }
    let mut s = base.clone();
    s[13][0] = 7; // a flag byte
    let mut bad = parts.clone();
    bad[1] = encode(&s);
    assert!(assert_refused(merge(&p, &o, &bad), 1, "flag 7").contains("neither 0 nor 1"));
}

#[test]
fn too_many_nodes_are_refused_before_any_is_read() {
    let (p, o, parts) = setup();
    let many: Vec<&[u8]> = std::iter::repeat_n(parts[0].as_slice(), 1_000_000).collect();
    let t = std::time::Instant::now();
    let e = monte_carlo_merge_bytes(&p, &o, &many, &AtomicBool::new(false)).unwrap_err();
    assert!(t.elapsed().as_secs_f64() < 0.5, "took {:?}", t.elapsed());
    assert!(e.to_string().contains("between 1 and 4 nodes"), "{e}");
    let cancel = AtomicBool::new(true);
    let s: Vec<&[u8]> = parts.iter().map(|b| b.as_slice()).collect();
    assert_eq!(monte_carlo_merge_bytes(&p, &o, &s, &cancel).unwrap_err(), Error::Cancelled);
}
