//! The cost of the environment's FE step with the drag bit (`bit_model = rgd`) against the
//! paper bit's, for callgrind's instruction counts (valid on a loaded machine):
//! `valgrind --tool=callgrind cargo-built-binary MODEL LANES INTERVALS` twice with two interval
//! counts; the difference over the extra intervals is the per-interval cost (see docs/rgd.md).
//! `MODEL` is `paper` or `rgd`, `LANES` 1 or 8. Prints the checksum; asserts nothing.
use stickslip_core::env::*;
use stickslip_core::BitModel;

#[inline(always)]
fn run<const L: usize>(m: &EnvModel, intervals: usize) -> f64 {
    let (one, _) =
        warm_up(m, &ResetSpec { warmup_intervals: Some(1), ..ResetSpec::new(1, [-0.5, 0.5], m.friction()) }).unwrap();
    let mut b = EnvBlock::<L>::new(m);
    for k in 0..L {
        b.copy_lane_from(k, &one, 0);
    }
    let a = [[-0.5, 0.5]; L];
    let mut acc = 0.0;
    for _ in 0..intervals {
        acc += m.simd.run(
            #[inline(always)]
            || b.interval(m, &a)[0].reward,
        );
    }
    acc
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let model = BitModel::from_name(args.get(1).map_or("rgd", |s| s.as_str())).expect("paper or rgd");
    let lanes: usize = args.get(2).map_or(1, |s| s.parse().unwrap());
    let intervals: usize = args.get(3).map_or(10, |s| s.parse().unwrap());
    let cfg = EnvConfig { bit_model: model, wob_min_n: 50e3, wob_max_n: 150e3, ..EnvConfig::default() };
    let m = EnvModel::new(&cfg).unwrap();
    let x = match lanes {
        1 => run::<1>(&m, intervals),
        8 => run::<8>(&m, intervals),
        _ => panic!("LANES must be 1 or 8"),
    };
    println!("{} {} lanes {intervals} intervals on {}: {x}", model.name(), lanes, m.simd.name());
}
