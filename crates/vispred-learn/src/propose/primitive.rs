//! Primitive candidates of the grammar: one visual-vocabulary assertion per relation and
//! ordered pair of types and per property and type; single-feature thresholds at midpoints of
//! the values the data shows; and same-feature comparisons between two objects. Nothing here
//! knows an environment: the inputs are the types, their learner-visible features, the
//! vocabulary and the data. Names are composed from type and feature names, so each is
//! fitted to the identifier rule ([`fit_name`]): long ones are cut and hashed, the same way on
//! every run.

use vispred_core::name::fit_name;
use vispred_core::{Property, Relation, TypeId, TypeTable};

use crate::candidate::{Candidate, Comparison, Provenance, Template};
use crate::data::Dataset;

/// How many candidates each template may contribute per type (or type pair) and feature.
#[derive(Clone, Debug)]
pub struct PrimitiveCaps {
    pub thresholds_per_feature: usize,
    pub closeness_per_feature: usize,
    /// The narrowest gap, as a fraction of a feature's range, a threshold may sit in: a
    /// boundary squeezed between two nearby values fits the data by accident more often than
    /// it describes the world.
    pub min_margin: f64,
}

impl Default for PrimitiveCaps {
    fn default() -> Self {
        PrimitiveCaps { thresholds_per_feature: 8, closeness_per_feature: 3, min_margin: 0.15 }
    }
}

/// The types objects can have (every declared type but the root).
fn object_types(types: &TypeTable) -> Vec<TypeId> {
    types.ids().filter(|&t| t != TypeId(0)).collect()
}

fn prov(origin: &str, iteration: usize) -> Provenance {
    Provenance { origin: origin.into(), iteration, ..Provenance::default() }
}

/// The vocabulary candidates (they do not depend on data).
pub fn vocabulary(types: &TypeTable, iteration: usize) -> Vec<Candidate> {
    let ts = object_types(types);
    let mut out = Vec::new();
    for rel in Relation::ALL {
        for &a in &ts {
            for &b in &ts {
                out.push(Candidate {
                    name: fit_name(&format!("{:?}_{}_{}", rel, types.name(a), types.name(b))),
                    params: vec![a, b],
                    template: Template::Relation(rel),
                    cost: 3.0,
                    provenance: prov("grammar:relation", iteration),
                });
            }
        }
    }
    for prop in Property::all() {
        for &a in &ts {
            out.push(Candidate {
                name: fit_name(&format!("{}_{}", prop.ident(), types.name(a))),
                params: vec![a],
                template: Template::Property(prop),
                cost: 2.0,
                provenance: prov("grammar:property", iteration),
            });
        }
    }
    out
}

/// The shortest decimal strictly between `lo` and `hi` (lo < hi), for readable thresholds.
pub fn nice_between(lo: f64, hi: f64) -> f64 {
    let mid = (lo + hi) / 2.0;
    for digits in 0..12 {
        let scale = 10f64.powi(digits);
        let v = (mid * scale).round() / scale;
        if v > lo && v < hi {
            return v;
        }
    }
    mid
}

/// A number as part of a name: `0.245` → `0p245`, `-1.5` → `m1p5`.
pub fn name_number(v: f64) -> String {
    format!("{v}").replace('-', "m").replace('.', "p")
}

/// The `k` thresholds with the widest margins: midpoints of the `k` largest gaps between
/// consecutive distinct values (sorted), in increasing order, each with its margin as a
/// fraction of the values' range. A wide gap is where the data puts a boundary most clearly,
/// and a boundary there is least likely to move on new data.
fn widest_gaps(values: &[f64], k: usize) -> Vec<(f64, f64)> {
    let range = values.last().zip(values.first()).map_or(0.0, |(hi, lo)| hi - lo);
    let mut gaps: Vec<(f64, usize)> = values.windows(2).enumerate().map(|(i, w)| (w[1] - w[0], i)).collect();
    gaps.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut picked: Vec<(usize, f64)> = gaps.iter().take(k).map(|g| (g.1, g.0)).collect();
    picked.sort_by_key(|p| p.0);
    picked
        .into_iter()
        .map(|(i, gap)| (nice_between(values[i], values[i + 1]), if range > 0.0 { gap / range } else { 1.0 }))
        .collect()
}

/// Image-space features (pixel boxes) depend on the camera, not only on the world: candidates
/// over them cost more, so world features win ties.
fn feature_cost(f: &str) -> f64 {
    if f.starts_with("bbox_") { 2.0 } else { 0.0 }
}

/// The learner-visible features of type `t`.
fn visible_features(types: &TypeTable, t: TypeId) -> Vec<String> {
    types.ty(t).features.iter().filter(|f| f.visible).map(|f| f.name.clone()).collect()
}

/// Feature thresholds and comparisons from the values in `data` (distinct names: two gaps
/// whose readable midpoints coincide give one candidate).
pub fn from_features(types: &TypeTable, data: &Dataset, caps: &PrimitiveCaps, iteration: usize) -> Vec<Candidate> {
    let mut out = features_raw(types, data, caps, iteration);
    let mut seen = std::collections::HashSet::new();
    out.retain(|c| seen.insert(c.name.clone()));
    out
}

fn features_raw(types: &TypeTable, data: &Dataset, caps: &PrimitiveCaps, iteration: usize) -> Vec<Candidate> {
    let ts = object_types(types);
    let mut out = Vec::new();
    for &t in &ts {
        for f in visible_features(types, t) {
            let mut values: Vec<f64> = Vec::new();
            for s in data.states() {
                for o in s.objects.of_type(&s.types, t) {
                    if let Ok(v) = s.get_visible(o, &f)
                        && v.is_finite()
                    {
                        values.push(v);
                    }
                }
            }
            values.sort_by(f64::total_cmp);
            values.dedup();
            for (v, margin) in widest_gaps(&values, caps.thresholds_per_feature) {
                if margin < caps.min_margin {
                    continue;
                }
                for above in [true, false] {
                    out.push(Candidate {
                        name: fit_name(&format!(
                            "{f}_{}_{}_{}",
                            if above { "gt" } else { "lt" },
                            name_number(v),
                            types.name(t)
                        )),
                        params: vec![t],
                        template: Template::Threshold { feature: f.clone(), above, value: v },
                        // Arity + 1, 2 for the constant it carries (a number read off the
                        // data, so a vocabulary assertion that splits the data alike wins), and
                        // up to 0.5 more for a narrow margin: of two thresholds that split the
                        // data alike, the one in the wider gap wins.
                        cost: 4.0 + feature_cost(&f) + 0.5 * (1.0 - margin),
                        provenance: prov("grammar:threshold", iteration),
                    });
                }
            }
        }
    }
    for (i, &a) in ts.iter().enumerate() {
        for &b in &ts[i..] {
            let fb = visible_features(types, b);
            for f in visible_features(types, a).into_iter().filter(|f| fb.contains(f)) {
                for (x, y) in [(a, b), (b, a)] {
                    if x == y && (x, y) != (a, b) {
                        continue;
                    }
                    out.push(Candidate {
                        name: fit_name(&format!("{f}_lt_{}_{}", types.name(x), types.name(y))),
                        params: vec![x, y],
                        template: Template::Compare { feature: f.clone(), cmp: Comparison::Less },
                        cost: 3.0 + feature_cost(&f),
                        provenance: prov("grammar:compare", iteration),
                    });
                }
                for (eps, margin) in closeness(data, a, b, &f, caps) {
                    out.push(Candidate {
                        name: fit_name(&format!("{f}_close_{}_{}_{}", name_number(eps), types.name(a), types.name(b))),
                        params: vec![a, b],
                        template: Template::Compare { feature: f.clone(), cmp: Comparison::Close(eps) },
                        cost: 4.0 + feature_cost(&f) + 0.5 * (1.0 - margin),
                        provenance: prov("grammar:compare", iteration),
                    });
                }
            }
        }
    }
    out
}

/// Tolerances for "close" comparisons between objects of types `a` and `b`: thresholds in the
/// widest gaps between the differences the data shows (margins as for thresholds), the
/// smallest first. "Equal up to noise" and "apart" separate where the data leaves room.
fn closeness(data: &Dataset, a: TypeId, b: TypeId, f: &str, caps: &PrimitiveCaps) -> Vec<(f64, f64)> {
    let mut diffs: Vec<f64> = Vec::new();
    for s in data.states() {
        let (xs, ys) = (s.objects.of_type(&s.types, a), s.objects.of_type(&s.types, b));
        for &x in &xs {
            for &y in &ys {
                if x == y {
                    continue;
                }
                if let (Ok(u), Ok(v)) = (s.get_visible(x, f), s.get_visible(y, f)) {
                    let d = (u - v).abs();
                    if d.is_finite() {
                        diffs.push(d);
                    }
                }
            }
        }
    }
    diffs.sort_by(f64::total_cmp);
    diffs.dedup();
    widest_gaps(&diffs, caps.closeness_per_feature)
        .into_iter()
        .filter(|&(e, margin)| e > 0.0 && margin >= caps.min_margin)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds_are_short_decimals_between_values() {
        assert_eq!(nice_between(0.2225, 0.2675), 0.25);
        assert_eq!(nice_between(0.21, 0.22), 0.215);
        assert_eq!(nice_between(1.0, 2.0), 1.5);
        assert_eq!(nice_between(-0.5, 0.5), 0.0);
        assert_eq!(name_number(-0.245), "m0p245");
    }

    #[test]
    fn thresholds_sit_in_the_widest_gaps() {
        let v = [0.2225, 0.2675, 0.3125, 0.7];
        let at = |k| widest_gaps(&v, k).into_iter().map(|x| x.0).collect::<Vec<_>>();
        assert_eq!(at(1), vec![0.5]);
        assert_eq!(at(2), vec![0.25, 0.5]);
        assert_eq!(at(9).len(), 3);
        let margins = widest_gaps(&v, 3);
        assert!(margins[2].1 > 0.8 && margins[0].1 < 0.1, "{margins:?}");
    }

    #[test]
    fn vocabulary_enumerates_every_relation_pair_and_property_type() {
        let mut t = TypeTable::new();
        t.add_with_features("robot", None, vec![]).unwrap();
        t.add_with_features("block", None, vec![]).unwrap();
        let v = vocabulary(&t, 1);
        // 11 relations x 2 x 2 ordered type pairs + 19 properties (colours included) x 2 types.
        assert_eq!(v.len(), 11 * 4 + 19 * 2);
        assert!(v.iter().any(|c| c.name == "Holding_robot_block"));
        assert!(v.iter().any(|c| c.name == "Red_block"));
    }

    #[test]
    fn names_of_long_type_names_keep_the_identifier_rule() {
        let mut t = TypeTable::new();
        t.add_with_features("manipulator_arm_with_a_long_descriptive_name", None, vec![]).unwrap();
        t.add_with_features("container_with_a_rather_long_descriptive_name", None, vec![]).unwrap();
        let v = vocabulary(&t, 1);
        let mut names: Vec<&str> = v.iter().map(|c| c.name.as_str()).collect();
        assert!(names.iter().all(|n| vispred_core::name::check_name(n).is_ok()), "{names:?}");
        assert!(names.iter().any(|n| n.len() == vispred_core::name::MAX_NAME_LEN), "some were cut");
        assert_eq!(vocabulary(&t, 1), v);
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), v.len());
    }
}
