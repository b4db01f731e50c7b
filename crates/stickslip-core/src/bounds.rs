//! [`FieldBound`]: the range a parameter field accepts, as its check applies it (a leaf module).
//! Every part keeps its rows beside its check (`model::bounds`, `sim::bounds`, `bitrock::bounds`,
//! ...); [`crate::env::FIELD_BOUNDS`] lists them all and is exported
//! (`stickslip._native.FIELD_BOUNDS`, the ranges the docs show), and the checks call
//! [`FieldBound::check`] on those rows, so what is exported is what is checked.

use crate::{check, num, Error, Result};

/// The range a parameter field accepts. `also` says what else bounds the field (another
/// field, a whole number of time steps, ...), checked besides.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldBound {
    /// the parameter class (the Python dataclass): `EnvConfig`, `TopDrive`, `Params`, `Section`, ...
    pub class: &'static str,
    /// the field's name in its class
    pub field: &'static str,
    pub lo: f64,
    /// the top of the range; `f64::INFINITY` for any finite value (`[lo, ∞)`)
    pub hi: f64,
    /// whether `lo` itself is refused (`(lo, hi]`)
    pub lo_open: bool,
    /// a pair `(a, b)` of values, each in the range, with `a <= b`
    pub pair: bool,
    pub unit: &'static str,
    /// what else bounds the field, or ""
    pub also: &'static str,
}

impl FieldBound {
    pub(crate) const fn new(class: &'static str, field: &'static str, lo: f64, hi: f64, unit: &'static str) -> Self {
        FieldBound { class, field, lo, hi, lo_open: false, pair: false, unit, also: "" }
    }
    pub(crate) const fn open_low(self) -> Self {
        FieldBound { lo_open: true, ..self }
    }
    pub(crate) const fn pair(self) -> Self {
        FieldBound { pair: true, ..self }
    }
    pub(crate) const fn also(self, also: &'static str) -> Self {
        FieldBound { also, ..self }
    }
    /// The same range for a field of the same name in another class.
    pub(crate) const fn of(self, class: &'static str) -> Self {
        FieldBound { class, ..self }
    }

    /// The name an error gives the field (`drive.torque_limit_nm`, `rop.wob_ref_n`, ...; a
    /// section's and the string's fields are named under their prefix by [`FieldBound::check_named`]).
    pub fn path(&self) -> String {
        let part = match self.class {
            "TopDrive" => "drive.",
            "RateOfPenetration" => "rop.",
            "RewardWeights" => "reward.",
            "BitRock" => "bit.",
            "DragBit" => "drag_bit.",
            "AxialString" => "axial.",
            "Hook" => "hook.",
            "Sensors" => "sensors.",
            "PdfGrid" => "pdf_grid.",
            _ => "",
        };
        format!("{part}{}", self.field)
    }

    /// `v` within the range.
    pub fn check(&self, v: f64) -> Result<()> {
        self.check_named(&self.path(), v)
    }

    /// [`FieldBound::check`] with the error naming the field `name` (a part checked under a prefix).
    /// A value must be finite, also where the range is unbounded above.
    pub fn check_named(&self, name: &str, v: f64) -> Result<()> {
        let above_lo = if self.lo_open { v > self.lo } else { v >= self.lo };
        if above_lo && v <= self.hi && v.is_finite() {
            return Ok(());
        }
        let (open, close) = (if self.lo_open { "(" } else { "[" }, if self.hi.is_finite() { "]" } else { ")" });
        Err(Error::invalid(
            name,
            v,
            format!("must be in {open}{}, {}{close} ({})", num(self.lo), num(self.hi), self.unit),
        ))
    }

    /// A count (an integer field) within the range.
    pub fn check_count(&self, name: &str, n: usize) -> Result<()> {
        self.check_integer(name, n as f64)
    }

    /// An integer field's value `v` (a count, or a negative number its type refuses) within the
    /// range, which the error states as whole numbers.
    pub fn check_integer(&self, name: &str, v: f64) -> Result<()> {
        if v >= self.lo && v <= self.hi {
            return Ok(());
        }
        Err(Error::invalid(name, v, format!("must be an integer in [{}, {}] ({})", self.lo, self.hi, self.unit)))
    }

    /// A pair `(a, b)` with `lo <= a <= b <= hi`, named `field[0]`, `field[1]`.
    pub fn check_pair(&self, p: (f64, f64)) -> Result<()> {
        range(&self.path(), p, self.lo, self.hi)
    }
}

/// `(lo, hi)` with `lo_ok <= lo <= hi <= hi_ok`, named `name[0]`, `name[1]`.
pub(crate) fn range(name: &str, (lo, hi): (f64, f64), lo_ok: f64, hi_ok: f64) -> Result<()> {
    check::within(&format!("{name}[0]"), lo, lo_ok, hi_ok, "-")?;
    check::within(&format!("{name}[1]"), hi, lo, hi_ok, &format!("and >= {name}[0] = {lo}"))
}
