//! What the agent observes: the kinds ([`Observation`]) and their table
//! ([`OBSERVATION_TABLE`]), which lists each kind's entries by name, with what
//! they are normalised by. [`ObservationSpec::write`] is the one place an observation
//! is written, entry by entry from the table, so a kind's length is its list of
//! entries and no entry can be left unwritten.
//!
//! Adding a kind: a variant of [`Observation`] and its row in [`OBSERVATION_TABLE`]
//! (same order); a new entry also needs its [`Source`] and its arm in
//! [`ObservationSpec::write`] (all in this file).

/// What the agent observes: surface measurements only, or also the downhole
/// bit-speed channel (delayed, at a lower rate). The variants are in the order of
/// [`OBSERVATION_TABLE`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Observation {
    /// Surface measurements and the downhole mean bit speed.
    Full,
    /// Surface measurements only.
    Surface,
    /// Surface measurements and the downhole mean, min and max bit speed over each period
    /// (a mud-pulse telemetry summary).
    Telemetry,
}

/// Observation entries without the downhole channel.
pub const OBS_BASE: usize = SURFACE.len();
/// Observations are clipped to ±this.
pub const OBS_BOUND: f64 = 10.0;

/// Where an observation entry's value comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Source {
    SurfaceSpeedMean,
    SurfaceSpeedMin,
    SurfaceSpeedMax,
    SurfaceTorqueMean,
    SurfaceTorqueMin,
    SurfaceTorqueMax,
    Wob,
    SpeedAction,
    WobAction,
    DownholeMean,
    DownholeMin,
    DownholeMax,
}

/// One entry of an observation vector: its name, what it is normalised by (an
/// [`EnvConfig`](super::EnvConfig) field, or `-`) and what it is.
#[derive(Clone, Copy, Debug)]
pub struct ObsEntry {
    pub name: &'static str,
    pub normalised_by: &'static str,
    pub doc: &'static str,
    pub(super) source: Source,
}

/// One observation kind: its name, what it is and its entries in order.
#[derive(Clone, Copy, Debug)]
pub struct ObservationSpec {
    pub kind: Observation,
    pub name: &'static str,
    pub doc: &'static str,
    pub entries: &'static [ObsEntry],
}

const fn entry(name: &'static str, normalised_by: &'static str, doc: &'static str, source: Source) -> ObsEntry {
    ObsEntry { name, normalised_by, doc, source }
}

const SPEED: &str = "speed_max_rad_s";
const TORQUE: &str = "drive.torque_limit_nm";

/// The surface measurements and the last action: the first entries of every kind.
const SURFACE: [ObsEntry; 9] = [
    entry("surface_speed", SPEED, "top-drive speed, mean over the interval", Source::SurfaceSpeedMean),
    entry("surface_speed_min", SPEED, "top-drive speed, min over the interval", Source::SurfaceSpeedMin),
    entry("surface_speed_max", SPEED, "top-drive speed, max over the interval", Source::SurfaceSpeedMax),
    entry("surface_torque", TORQUE, "torque in the top element, mean over the interval", Source::SurfaceTorqueMean),
    entry("surface_torque_min", TORQUE, "torque in the top element, min over the interval", Source::SurfaceTorqueMin),
    entry("surface_torque_max", TORQUE, "torque in the top element, max over the interval", Source::SurfaceTorqueMax),
    entry(
        "wob",
        "wob_max_n",
        "the actual WOB at the interval's end (bit_model = rgd: as the surface measures it, weight less hook load)",
        Source::Wob,
    ),
    entry("last_speed_action", "-", "the last action's speed entry", Source::SpeedAction),
    entry("last_wob_action", "-", "the last action's WOB entry", Source::WobAction),
];
const DH_MEAN: ObsEntry = entry(
    "downhole_bit_speed",
    SPEED,
    "downhole bit speed: mean over downhole_period_s, downhole_delay_s old",
    Source::DownholeMean,
);
const DH_MIN: ObsEntry =
    entry("downhole_bit_speed_min", SPEED, "downhole bit speed: min over the same period", Source::DownholeMin);
const DH_MAX: ObsEntry =
    entry("downhole_bit_speed_max", SPEED, "downhole bit speed: max over the same period", Source::DownholeMax);

const S: [ObsEntry; 9] = SURFACE;

/// The observation kinds, in the order of [`Observation`]'s variants, with their entries
/// (exported to Python as `OBSERVATION_TABLE`; `OBS_DIMS` are their lengths).
pub const OBSERVATION_TABLE: [ObservationSpec; 3] = [
    ObservationSpec {
        kind: Observation::Full,
        name: "full",
        doc: "surface measurements and the downhole mean bit speed",
        entries: &[S[0], S[1], S[2], S[3], S[4], S[5], S[6], S[7], S[8], DH_MEAN],
    },
    ObservationSpec {
        kind: Observation::Surface,
        name: "surface",
        doc: "surface (rig) measurements only",
        entries: &SURFACE,
    },
    ObservationSpec {
        kind: Observation::Telemetry,
        name: "telemetry",
        doc: "surface measurements and the downhole mean, min and max bit speed of each period (mud-pulse telemetry)",
        entries: &[S[0], S[1], S[2], S[3], S[4], S[5], S[6], S[7], S[8], DH_MEAN, DH_MIN, DH_MAX],
    },
];

/// The most entries one observation kind has (one slot of the history).
pub(super) const OBS_ENTRIES_MAX: usize = {
    let (mut n, mut i) = (0, 0);
    while i < OBSERVATION_TABLE.len() {
        if OBSERVATION_TABLE[i].entries.len() > n {
            n = OBSERVATION_TABLE[i].entries.len();
        }
        i += 1;
    }
    n
};

impl Observation {
    pub const NAMES: [&'static str; OBSERVATION_TABLE.len()] = {
        let mut names = [""; OBSERVATION_TABLE.len()];
        let mut i = 0;
        while i < names.len() {
            names[i] = OBSERVATION_TABLE[i].name;
            i += 1;
        }
        names
    };
    pub fn from_name(name: &str) -> Option<Self> {
        OBSERVATION_TABLE.iter().find(|s| s.name == name).map(|s| s.kind)
    }
    /// How many downhole entries the observation has.
    pub fn downhole_entries(self) -> usize {
        self.spec().entries.len() - OBS_BASE
    }
    pub fn name(self) -> &'static str {
        self.spec().name
    }
    /// The kind's row of [`OBSERVATION_TABLE`].
    pub fn spec(self) -> &'static ObservationSpec {
        &OBSERVATION_TABLE[self as usize]
    }
}

/// What one observation is computed from (one lane after one interval), all SI.
pub(super) struct Measured<'a> {
    pub out: &'a super::report::IntervalOut,
    /// the measurement noise on the 3 surface speeds, 3 torques and the WOB
    pub noise: &'a [f64; 7],
    pub action: [f64; 2],
    /// the downhole channel's last mean, min and max
    pub downhole: [f64; 3],
}

impl ObservationSpec {
    /// Write this kind's entries of `x` into `obs` (normalised, clipped to ±[`OBS_BOUND`]):
    /// speeds by `1/speed_max_rad_s`, torques by `1/drive.torque_limit_nm`, WOB by
    /// `wob_max_n`.
    pub(super) fn write(&self, c: &super::EnvConfig, x: &Measured<'_>, obs: &mut [f32]) {
        let ws = 1.0 / c.speed_max_rad_s;
        let ts = 1.0 / c.drive.torque_limit_nm;
        let (o, e) = (x.out, x.noise);
        for (dst, entry) in obs.iter_mut().zip(self.entries) {
            let v = match entry.source {
                Source::SurfaceSpeedMean => (o.surface_speed_mean + e[0]) * ws,
                Source::SurfaceSpeedMin => (o.surface_speed_min + e[1]) * ws,
                Source::SurfaceSpeedMax => (o.surface_speed_max + e[2]) * ws,
                Source::SurfaceTorqueMean => (o.surface_torque_mean + e[3]) * ts,
                Source::SurfaceTorqueMin => (o.surface_torque_min + e[4]) * ts,
                Source::SurfaceTorqueMax => (o.surface_torque_max + e[5]) * ts,
                Source::Wob => (o.wob + e[6]) / c.wob_max_n,
                Source::SpeedAction => x.action[0],
                Source::WobAction => x.action[1],
                Source::DownholeMean => x.downhole[0] * ws,
                Source::DownholeMin => x.downhole[1] * ws,
                Source::DownholeMax => x.downhole[2] * ws,
            };
            *dst = v.clamp(-OBS_BOUND, OBS_BOUND) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_in_the_order_of_the_variants_and_names_its_entries_once() {
        for (i, s) in OBSERVATION_TABLE.iter().enumerate() {
            assert_eq!(s.kind as usize, i, "{}", s.name);
            assert_eq!(Observation::from_name(s.name), Some(s.kind));
            // every kind starts with the surface entries
            assert!(s.entries.iter().zip(&SURFACE).all(|(a, b)| a.source == b.source));
            let mut names: Vec<_> = s.entries.iter().map(|e| e.name).collect();
            names.sort();
            names.dedup();
            assert_eq!(names.len(), s.entries.len(), "{}: an entry is listed twice", s.name);
        }
    }
}
