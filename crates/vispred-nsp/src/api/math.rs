//! Python builtins Starlark lacks (`sum`, `round`, `pow`) and a `math` module, with Python's
//! semantics where predicates can tell the difference.

use starlark::environment::GlobalsBuilder;
use starlark::eval::Evaluator;
use starlark::starlark_module;
use starlark::values::float::UnpackFloat;
use starlark::values::list_or_tuple::UnpackListOrTuple;
use starlark::values::{Heap, Value};

/// Integers beyond this magnitude make `pow` return a float instead of an exact integer, so a
/// program cannot make one native call compute a huge number.
const EXACT_POW_LIMIT: i64 = 1 << 53;

fn as_int(v: Value) -> Option<i64> {
    if v.get_type() != "int" {
        return None;
    }
    v.unpack_i32().map(i64::from).or_else(|| v.to_str().parse().ok())
}

fn int_value(heap: Heap<'_>, v: i64) -> Value<'_> {
    match i32::try_from(v) {
        Ok(small) => heap.alloc(small),
        Err(_) => heap.alloc(v),
    }
}

/// `base ** exp` for a non-negative integer exponent, exact while the result stays small.
fn exact_int_pow(base: i64, exp: i64) -> Option<i64> {
    match base {
        0 => Some(i64::from(exp == 0)),
        1 => Some(1),
        -1 => Some(if exp % 2 == 0 { 1 } else { -1 }),
        _ if exp > 64 => None,
        _ => {
            let mut acc: i64 = 1;
            for _ in 0..exp {
                acc = acc.checked_mul(base).filter(|a| a.abs() <= EXACT_POW_LIMIT)?;
            }
            Some(acc)
        }
    }
}

#[starlark_module]
pub(crate) fn builtins(builder: &mut GlobalsBuilder) {
    /// `sum(iterable, start=0)`.
    fn sum<'v>(
        #[starlark(require = pos)] iterable: Value<'v>,
        #[starlark(default = 0)] start: Value<'v>,
        eval: &mut Evaluator<'v, '_, '_>,
    ) -> starlark::Result<Value<'v>> {
        let heap = eval.heap();
        let mut acc = start;
        for x in iterable.iterate(heap)? {
            acc = acc.add(x, heap)?;
        }
        Ok(acc)
    }

    /// `round(x)` gives an int, `round(x, n)` a float; halves round to even, as in Python.
    fn round<'v>(
        #[starlark(require = pos)] x: UnpackFloat,
        #[starlark(require = pos)] ndigits: Option<i32>,
        heap: Heap<'v>,
    ) -> anyhow::Result<Value<'v>> {
        match ndigits {
            None => {
                let r = x.0.round_ties_even();
                if !r.is_finite() || r.abs() > 9e15 {
                    anyhow::bail!("cannot round {} to an integer", x.0);
                }
                Ok(int_value(heap, r as i64))
            }
            Some(n) => {
                let scale = 10f64.powi(n.clamp(-308, 308));
                Ok(heap.alloc((x.0 * scale).round_ties_even() / scale))
            }
        }
    }

    /// `pow(x, y)` (and `x ** y`, which the normaliser rewrites to it); `pow(x, y, m)` for
    /// integers.
    fn pow<'v>(
        #[starlark(require = pos)] x: Value<'v>,
        #[starlark(require = pos)] y: Value<'v>,
        #[starlark(require = pos)] modulus: Option<i64>,
        heap: Heap<'v>,
    ) -> anyhow::Result<Value<'v>> {
        if let (Some(b), Some(e)) = (as_int(x), as_int(y)) {
            if let Some(m) = modulus {
                anyhow::ensure!(m != 0 && e >= 0, "pow(x, y, m) needs m != 0 and y >= 0");
                return Ok(int_value(heap, mod_pow(b, e, m)));
            }
            if e >= 0
                && let Some(v) = exact_int_pow(b, e)
            {
                return Ok(int_value(heap, v));
            }
        }
        anyhow::ensure!(modulus.is_none(), "pow(x, y, m) is only defined for integers");
        let (UnpackFloat(b), UnpackFloat(e)) = (unpack_float(x)?, unpack_float(y)?);
        if b == 0.0 && e < 0.0 {
            anyhow::bail!("0.0 cannot be raised to a negative power");
        }
        Ok(heap.alloc(b.powf(e)))
    }
}

fn mod_pow(base: i64, mut exp: i64, m: i64) -> i64 {
    let m = i128::from(m);
    let mut b = i128::from(base).rem_euclid(m);
    let mut acc: i128 = 1 % m;
    while exp > 0 {
        if exp & 1 == 1 {
            acc = acc * b % m;
        }
        b = b * b % m;
        exp >>= 1;
    }
    acc as i64
}

fn unpack_float(v: Value) -> anyhow::Result<UnpackFloat> {
    use starlark::values::UnpackValue;
    UnpackFloat::unpack_value(v)
        .ok()
        .flatten()
        .ok_or_else(|| anyhow::anyhow!("expected a number, got a value of type `{}`", v.get_type()))
}

fn domain(name: &str, x: f64) -> anyhow::Error {
    anyhow::anyhow!("math.{name}({x}): math domain error")
}

#[starlark_module]
pub(crate) fn math_module(builder: &mut GlobalsBuilder) {
    const pi: f64 = std::f64::consts::PI;
    const e: f64 = std::f64::consts::E;
    const tau: f64 = std::f64::consts::TAU;
    const inf: f64 = f64::INFINITY;
    const nan: f64 = f64::NAN;

    fn sqrt(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        if x.0 < 0.0 { Err(domain("sqrt", x.0)) } else { Ok(x.0.sqrt()) }
    }
    fn exp(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        Ok(x.0.exp())
    }
    fn log(
        #[starlark(require = pos)] x: UnpackFloat,
        #[starlark(require = pos)] base: Option<UnpackFloat>,
    ) -> anyhow::Result<f64> {
        if x.0 <= 0.0 {
            return Err(domain("log", x.0));
        }
        Ok(match base {
            Some(b) => x.0.ln() / b.0.ln(),
            None => x.0.ln(),
        })
    }
    fn log10(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        if x.0 <= 0.0 { Err(domain("log10", x.0)) } else { Ok(x.0.log10()) }
    }
    fn log2(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        if x.0 <= 0.0 { Err(domain("log2", x.0)) } else { Ok(x.0.log2()) }
    }
    fn pow(
        #[starlark(require = pos)] x: UnpackFloat,
        #[starlark(require = pos)] y: UnpackFloat,
    ) -> anyhow::Result<f64> {
        Ok(x.0.powf(y.0))
    }
    fn sin(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        Ok(x.0.sin())
    }
    fn cos(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        Ok(x.0.cos())
    }
    fn tan(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        Ok(x.0.tan())
    }
    fn asin(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        if x.0.abs() > 1.0 { Err(domain("asin", x.0)) } else { Ok(x.0.asin()) }
    }
    fn acos(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        if x.0.abs() > 1.0 { Err(domain("acos", x.0)) } else { Ok(x.0.acos()) }
    }
    fn atan(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        Ok(x.0.atan())
    }
    fn atan2(
        #[starlark(require = pos)] y: UnpackFloat,
        #[starlark(require = pos)] x: UnpackFloat,
    ) -> anyhow::Result<f64> {
        Ok(y.0.atan2(x.0))
    }
    fn hypot(
        #[starlark(require = pos)] x: UnpackFloat,
        #[starlark(require = pos)] y: UnpackFloat,
        #[starlark(require = pos)] z: Option<UnpackFloat>,
    ) -> anyhow::Result<f64> {
        let z = z.map_or(0.0, |z| z.0);
        Ok((x.0 * x.0 + y.0 * y.0 + z * z).sqrt())
    }
    fn dist(
        #[starlark(require = pos)] p: UnpackListOrTuple<UnpackFloat>,
        #[starlark(require = pos)] q: UnpackListOrTuple<UnpackFloat>,
    ) -> anyhow::Result<f64> {
        anyhow::ensure!(p.items.len() == q.items.len(), "math.dist needs points of the same dimension");
        Ok(p.items.iter().zip(&q.items).map(|(a, b)| (a.0 - b.0).powi(2)).sum::<f64>().sqrt())
    }
    fn degrees(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        Ok(x.0.to_degrees())
    }
    fn radians(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        Ok(x.0.to_radians())
    }
    fn fabs(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<f64> {
        Ok(x.0.abs())
    }
    fn floor<'v>(#[starlark(require = pos)] x: UnpackFloat, heap: Heap<'v>) -> anyhow::Result<Value<'v>> {
        to_int(heap, x.0.floor())
    }
    fn ceil<'v>(#[starlark(require = pos)] x: UnpackFloat, heap: Heap<'v>) -> anyhow::Result<Value<'v>> {
        to_int(heap, x.0.ceil())
    }
    fn trunc<'v>(#[starlark(require = pos)] x: UnpackFloat, heap: Heap<'v>) -> anyhow::Result<Value<'v>> {
        to_int(heap, x.0.trunc())
    }
    fn copysign(
        #[starlark(require = pos)] x: UnpackFloat,
        #[starlark(require = pos)] y: UnpackFloat,
    ) -> anyhow::Result<f64> {
        Ok(x.0.copysign(y.0))
    }
    fn fmod(
        #[starlark(require = pos)] x: UnpackFloat,
        #[starlark(require = pos)] y: UnpackFloat,
    ) -> anyhow::Result<f64> {
        Ok(x.0 % y.0)
    }
    fn isclose(
        #[starlark(require = pos)] a: UnpackFloat,
        #[starlark(require = pos)] b: UnpackFloat,
        #[starlark(require = named, default = UnpackFloat(1e-9))] rel_tol: UnpackFloat,
        #[starlark(require = named, default = UnpackFloat(0.0))] abs_tol: UnpackFloat,
    ) -> anyhow::Result<bool> {
        let (a, b) = (a.0, b.0);
        Ok(a == b || (a - b).abs() <= (rel_tol.0 * a.abs().max(b.abs())).max(abs_tol.0))
    }
    fn isnan(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<bool> {
        Ok(x.0.is_nan())
    }
    fn isinf(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<bool> {
        Ok(x.0.is_infinite())
    }
    fn isfinite(#[starlark(require = pos)] x: UnpackFloat) -> anyhow::Result<bool> {
        Ok(x.0.is_finite())
    }
}

fn to_int(heap: Heap<'_>, v: f64) -> anyhow::Result<Value<'_>> {
    anyhow::ensure!(v.is_finite() && v.abs() <= 9e15, "cannot convert {v} to an integer");
    Ok(int_value(heap, v as i64))
}
