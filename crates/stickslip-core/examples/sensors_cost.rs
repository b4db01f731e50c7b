//! The cost of the shared sensors: 16 envs of RealisticSensing's physics for STEPS (default 200)
//! control intervals after their warm-ups, with the ideal sensors (v0) or the shared ones (v1);
//! the difference of two step counts is the cost of the steps alone.
//! Count instructions under callgrind (valid on a loaded machine), e.g.
//!
//!     cargo build --release --example sensors_cost
//!     STICKSLIP_SIMD=scalar valgrind --tool=callgrind target/release/examples/sensors_cost ideal [STEPS]
//!     STICKSLIP_SIMD=scalar valgrind --tool=callgrind target/release/examples/sensors_cost shared [STEPS]
//!
//! (valgrind 3.19 runs neither the AVX-512 nor the 8-lane AVX2 code: the scalar path.)
use stickslip_core::env::*;

fn main() {
    let shared = std::env::args().nth(1).as_deref() == Some("shared");
    let steps: usize = std::env::args().nth(2).map_or(200, |s| s.parse().expect("STEPS: a whole number"));
    let mut c = EnvConfig { observation: Observation::Surface, warmup_s: 5.0, ..EnvConfig::default() };
    if shared {
        let k = 10f64.sqrt();
        c.sensors = Sensors {
            ideal: false,
            speed_noise_rad_s: 0.05 * k,
            speed_rate_hz: 100.0,
            speed_quantum_rad_s: 1e-3,
            speed_latency_s: 0.01,
            torque_noise_nm: 300.0 * k,
            torque_rate_hz: 100.0,
            torque_quantum_nm: 1.0,
            torque_latency_s: 0.01,
            wob_noise_n: 5e3,
            wob_rate_hz: 100.0,
            wob_quantum_n: 10.0,
            wob_latency_s: 0.01,
            ..Sensors::default()
        };
    } else {
        (c.surface_speed_noise_rad_s, c.surface_torque_noise_nm, c.wob_noise_n) = (0.05, 300.0, 5e3);
    }
    let n = 16;
    let mut b = EnvBatch::new(&c, n).unwrap();
    let specs: Vec<ResetSpec> = (0..n).map(|i| ResetSpec::new(i as u64, [-0.5, 0.5], b.model().friction())).collect();
    b.reset(&(0..n).collect::<Vec<_>>(), &specs).unwrap();
    let mut out = vec![IntervalOut::default(); n];
    let mut obs = vec![0f32; c.obs_dim()];
    let mut sum = 0.0;
    for step in 0..steps {
        let a: Vec<[f64; 2]> = (0..n).map(|i| [((step + i) % 7) as f64 / 3.5 - 1.0, 0.5]).collect();
        b.step(&a, &mut out).unwrap();
        for (i, o) in out.iter().enumerate() {
            b.observe(i, o, &mut obs);
            sum += obs[0] as f64;
        }
    }
    println!("{} sensors: {sum}", if shared { "shared" } else { "ideal" });
}
