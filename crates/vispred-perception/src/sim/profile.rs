//! Perception profiles: how often simulated perception misjudges each kind of question, how
//! much worse it gets for small or occluded objects, how many of its misjudgements persist
//! (`persistence`), and what it can see at all. A profile is a TOML file; the presets
//! (`perfect`, `uniform-5`, `uniform-10`, `vlm-like`, `vlm-sticky`) are compiled in from
//! `profiles/*.toml`, whose comments say where their numbers come from. How answers, their
//! confidences and persistent misjudgements are drawn is in the `sim` module's doc.

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

use serde::Deserialize;
use toml::Spanned;
use vispred_core::input::{Cap, InputError, read_text};
use vispred_core::{Property, Relation, VisualQuery};

/// The shipped presets, as (name, TOML text).
pub const PRESETS: [(&str, &str); 5] = [
    ("perfect", include_str!("../../profiles/perfect.toml")),
    ("uniform-5", include_str!("../../profiles/uniform-5.toml")),
    ("uniform-10", include_str!("../../profiles/uniform-10.toml")),
    ("vlm-like", include_str!("../../profiles/vlm-like.toml")),
    ("vlm-sticky", include_str!("../../profiles/vlm-sticky.toml")),
];

/// A profile that cannot be used, located in its file.
#[derive(Debug, thiserror::Error, Clone)]
#[error("{}", self.located())]
pub struct ProfileError {
    pub file: String,
    /// 1-based; 0 when the problem has no place in the file (it cannot be read).
    pub line: usize,
    pub message: String,
    /// Why the file could not be read, when that is the problem.
    #[source]
    pub source: Option<Arc<InputError>>,
}

impl ProfileError {
    /// `file:line: message`; a read error's message names the file itself.
    fn located(&self) -> String {
        match (&self.source, self.line) {
            (Some(_), _) => self.message.clone(),
            (None, 0) => format!("{}: {}", self.file, self.message),
            (None, line) => format!("{}:{line}: {}", self.file, self.message),
        }
    }
}

/// What simulated perception answers about an object it cannot see.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Unseen {
    /// "No", as a cautious VLM answers about something it cannot make out.
    No,
    /// A per-assertion error saying the object cannot be seen in the crop.
    Error,
}

/// When an object named in an assertion counts as seen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sight {
    /// The least fraction of the object's mask pixels that must lie inside the crop.
    pub min_in_crop: f64,
    /// The least fraction of the object that must not be hidden by other objects.
    pub min_visible: f64,
    pub unseen: Unseen,
}

impl Default for Sight {
    fn default() -> Self {
        Sight { min_in_crop: 0.3, min_visible: 0.3, unseen: Unseen::No }
    }
}

/// How errors grow when objects are hard to make out.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Difficulty {
    /// An object filling less than this fraction of the crop is small.
    pub small_fraction: f64,
    /// The added error rate for an object that fills nothing of the crop, falling linearly to
    /// 0 at `small_fraction`.
    pub small_rate: f64,
    /// The added error rate for a fully occluded object, in proportion to the hidden fraction.
    pub occluded_rate: f64,
}

/// A resolved profile.
#[derive(Clone, Debug, PartialEq)]
pub struct PerceptionProfile {
    pub name: String,
    /// Where it came from: `preset` or the file's path.
    pub source: String,
    /// The error rate of a relation or property without its own entry.
    pub default_rate: f64,
    /// Per [`Relation::key`] / [`Property::key`].
    pub rates: BTreeMap<String, f64>,
    pub difficulty: Difficulty,
    pub sight: Sight,
    /// The share of misjudgements, in [0, 1], that persist: decided by the question and what
    /// the crop shows of its objects, not by the state or the view (0: every misjudgement is
    /// drawn afresh per state and view).
    pub persistence: f64,
    /// A hash of the profile's content, for cache namespaces.
    pub hash: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileProfile {
    name: Option<Spanned<String>>,
    #[allow(dead_code)]
    description: Option<String>,
    #[serde(default)]
    rates: BTreeMap<Spanned<String>, Spanned<f64>>,
    difficulty: Option<FileDifficulty>,
    sight: Option<FileSight>,
    persistence: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDifficulty {
    small_fraction: Option<Spanned<f64>>,
    small_rate: Option<Spanned<f64>>,
    occluded_rate: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSight {
    min_in_crop: Option<Spanned<f64>>,
    min_visible: Option<Spanned<f64>>,
    unseen: Option<Spanned<String>>,
}

impl PerceptionProfile {
    /// Every answer right (what the simulated backend did before profiles existed, minus
    /// seeing what the crop does not show).
    pub fn perfect() -> Self {
        Self::uniform(0.0)
    }

    /// One error rate for every question, no growth with difficulty (`--error-rate`).
    pub fn uniform(rate: f64) -> Self {
        let name = if rate == 0.0 { "perfect".to_string() } else { format!("uniform({rate})") };
        let mut p = PerceptionProfile {
            name,
            source: "--error-rate".into(),
            default_rate: rate,
            rates: BTreeMap::new(),
            difficulty: Difficulty::default(),
            sight: Sight::default(),
            persistence: 0.0,
            hash: String::new(),
        };
        p.hash = p.content_hash();
        p
    }

    /// A preset by name, or else a TOML file at `spec`: a regular file of at most
    /// [`Cap::PROFILE`] (a device, a FIFO or a larger file is refused before it is read).
    pub fn load(spec: &str) -> Result<Self, ProfileError> {
        if let Some((name, text)) = PRESETS.iter().find(|(n, _)| *n == spec) {
            let mut p = Self::parse(text, &format!("preset {name}"))?;
            p.source = "preset".into();
            return Ok(p);
        }
        let text = read_text(Path::new(spec), Cap::PROFILE).map_err(|e| ProfileError {
            file: spec.to_string(),
            line: 0,
            message: format!("{e}; presets are: {}", PRESETS.map(|p| p.0).join(", ")),
            source: Some(Arc::new(e)),
        })?;
        let mut p = Self::parse(&text, spec)?;
        p.source = spec.to_string();
        Ok(p)
    }

    /// Parses a profile's TOML text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, ProfileError> {
        let at = Located { text, file };
        let raw: FileProfile = toml::from_str(text).map_err(|e| at.err(e.span(), e.message().trim().to_string()))?;
        let (default_rate, rates) = at.rates(&raw.rates)?;
        let difficulty = raw.difficulty.as_ref().map_or(Ok(Difficulty::default()), |d| at.difficulty(d))?;
        let sight = raw.sight.as_ref().map_or(Ok(Sight::default()), |s| at.sight(s))?;
        let persistence = raw.persistence.as_ref().map_or(Ok(0.0), |v| at.rate("persistence", v))?;
        if let Some(n) = &raw.name
            && n.get_ref().chars().any(char::is_control)
        {
            return Err(at.err(Some(n.span()), "`name` contains a control character".into()));
        }
        let name = raw.name.as_ref().map(|n| n.get_ref().clone()).unwrap_or_else(|| file.to_string());
        let mut p = PerceptionProfile {
            name,
            source: file.to_string(),
            default_rate,
            rates,
            difficulty,
            sight,
            persistence,
            hash: String::new(),
        };
        p.hash = p.content_hash();
        Ok(p)
    }

    /// The error rate of `query` before difficulty.
    pub fn base_rate(&self, query: &VisualQuery) -> f64 {
        self.rates.get(query.key()).copied().unwrap_or(self.default_rate)
    }

    /// The error rate of `query` when the hardest of its objects fills `fill` of the crop and
    /// the most hidden one shows `visible` of itself.
    pub fn rate(&self, query: &VisualQuery, fill: f64, visible: f64) -> f64 {
        let d = &self.difficulty;
        let small = if d.small_fraction > 0.0 { (1.0 - fill / d.small_fraction).clamp(0.0, 1.0) } else { 0.0 };
        let hidden = (1.0 - visible).clamp(0.0, 1.0);
        (self.base_rate(query) + d.small_rate * small + d.occluded_rate * hidden).clamp(0.0, 1.0)
    }

    /// Whether any question can be answered wrongly.
    pub fn is_perfect(&self) -> bool {
        self.default_rate == 0.0
            && self.rates.values().all(|&r| r == 0.0)
            && self.difficulty.small_rate == 0.0
            && self.difficulty.occluded_rate == 0.0
    }

    /// A short hash of everything that decides answers (not the name or source).
    fn content_hash(&self) -> String {
        let mut h = blake3::Hasher::new();
        h.update(&self.default_rate.to_bits().to_le_bytes());
        for (k, v) in &self.rates {
            h.update(k.as_bytes());
            h.update(&v.to_bits().to_le_bytes());
        }
        let d = &self.difficulty;
        for x in [d.small_fraction, d.small_rate, d.occluded_rate, self.sight.min_in_crop, self.sight.min_visible] {
            h.update(&x.to_bits().to_le_bytes());
        }
        h.update(&[matches!(self.sight.unseen, Unseen::Error) as u8]);
        // Only when set: profiles without persistence keep the hashes (and cache namespaces)
        // they had before it existed.
        if self.persistence != 0.0 {
            h.update(b"persistence");
            h.update(&self.persistence.to_bits().to_le_bytes());
        }
        h.finalize().to_hex()[..12].to_string()
    }
}

/// The 1-based line of byte `offset` in `text`.
/// A profile's text and the name of its file: where errors are located.
struct Located<'a> {
    text: &'a str,
    file: &'a str,
}

impl Located<'_> {
    fn err(&self, span: Option<Range<usize>>, message: String) -> ProfileError {
        ProfileError {
            file: self.file.to_string(),
            line: span.map_or(0, |s| line_of(self.text, s.start)),
            message,
            source: None,
        }
    }

    fn rate(&self, key: &str, v: &Spanned<f64>) -> Result<f64, ProfileError> {
        let x = *v.get_ref();
        if (0.0..=1.0).contains(&x) {
            Ok(x)
        } else {
            Err(self.err(Some(v.span()), format!("`{key}` = {x}: a rate must be between 0 and 1")))
        }
    }

    /// `[rates]`: the default rate and the rate of each relation or property named.
    fn rates(
        &self,
        raw: &BTreeMap<Spanned<String>, Spanned<f64>>,
    ) -> Result<(f64, BTreeMap<String, f64>), ProfileError> {
        let known: Vec<&str> = Relation::ALL.iter().map(|r| r.key()).chain(Property::KEYS).collect();
        let mut default_rate = 0.0;
        let mut rates = BTreeMap::new();
        for (k, v) in raw {
            let key = k.get_ref().as_str();
            let value = self.rate(&format!("rates.{key}"), v)?;
            if key == "default" {
                default_rate = value;
            } else if known.contains(&key) {
                rates.insert(key.to_string(), value);
            } else {
                return Err(self.err(
                    Some(k.span()),
                    format!("`rates.{key}`: unknown relation or property (known: default, {})", known.join(", ")),
                ));
            }
        }
        Ok((default_rate, rates))
    }

    fn difficulty(&self, d: &FileDifficulty) -> Result<Difficulty, ProfileError> {
        let mut difficulty = Difficulty::default();
        if let Some(v) = &d.small_fraction {
            difficulty.small_fraction = self.rate("difficulty.small_fraction", v)?;
        }
        if let Some(v) = &d.small_rate {
            difficulty.small_rate = self.rate("difficulty.small_rate", v)?;
        }
        if let Some(v) = &d.occluded_rate {
            difficulty.occluded_rate = self.rate("difficulty.occluded_rate", v)?;
        }
        Ok(difficulty)
    }

    fn sight(&self, s: &FileSight) -> Result<Sight, ProfileError> {
        let mut sight = Sight::default();
        if let Some(v) = &s.min_in_crop {
            sight.min_in_crop = self.rate("sight.min_in_crop", v)?;
        }
        if let Some(v) = &s.min_visible {
            sight.min_visible = self.rate("sight.min_visible", v)?;
        }
        if let Some(v) = &s.unseen {
            sight.unseen = match v.get_ref().as_str() {
                "no" => Unseen::No,
                "error" => Unseen::Error,
                other => {
                    return Err(
                        self.err(Some(v.span()), format!("`sight.unseen` = \"{other}\": expected \"no\" or \"error\""))
                    );
                }
            }
        }
        Ok(sight)
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use vispred_core::ObjectId;

    #[test]
    fn presets_parse_and_differ() {
        let hashes: Vec<String> = PRESETS.iter().map(|(n, _)| PerceptionProfile::load(n).unwrap().hash).collect();
        for (i, h) in hashes.iter().enumerate() {
            assert!(hashes[i + 1..].iter().all(|o| o != h), "{:?}", PRESETS[i].0);
        }
        assert!(PerceptionProfile::load("perfect").unwrap().is_perfect());
        assert_eq!(PerceptionProfile::load("perfect").unwrap().hash, PerceptionProfile::perfect().hash);
        assert!(!PerceptionProfile::load("vlm-like").unwrap().is_perfect());
        let (like, sticky) =
            (PerceptionProfile::load("vlm-like").unwrap(), PerceptionProfile::load("vlm-sticky").unwrap());
        assert_eq!((like.persistence, sticky.persistence), (0.0, 0.5));
        assert_eq!(
            (&like.rates, like.default_rate, like.difficulty, like.sight),
            (&sticky.rates, sticky.default_rate, sticky.difficulty, sticky.sight)
        );
    }

    #[test]
    fn hashes_without_persistence_are_the_ones_they_were() {
        // Pinned: the cache namespaces of runs made before `persistence` existed.
        assert_eq!(PerceptionProfile::perfect().hash, "de8cbfe676d8");
        assert_eq!(PerceptionProfile::load("vlm-like").unwrap().hash, "5470e67b2d87");
        let e = PerceptionProfile::parse("persistence = 1.5\n", "p.toml").unwrap_err();
        assert!(e.line == 1 && e.message.contains("persistence"), "{e}");
    }

    #[test]
    fn unknown_keys_and_bad_rates_name_file_line_and_key() {
        let e =
            PerceptionProfile::parse("name = \"x\"\n[rates]\nholding = 0.1\nlevitating = 0.2\n", "p.toml").unwrap_err();
        assert_eq!((e.file.as_str(), e.line), ("p.toml", 4), "{e}");
        assert!(e.message.contains("rates.levitating") && e.message.contains("unknown"), "{e}");
        let e = PerceptionProfile::parse("[rates]\n\nleft_of = 1.5\n", "p.toml").unwrap_err();
        assert_eq!(e.line, 3, "{e}");
        assert!(e.message.contains("rates.left_of") && e.message.contains("between 0 and 1"), "{e}");
        let e = PerceptionProfile::parse("[sight]\nmin_visible = -0.1\n", "p.toml").unwrap_err();
        assert!(e.line == 2 && e.message.contains("sight.min_visible"), "{e}");
        let e = PerceptionProfile::parse("[difficulty]\nsmall_rate = 0.1\nblur = 2\n", "p.toml").unwrap_err();
        assert!(e.line == 3 && e.message.contains("blur"), "{e}");
        let e = PerceptionProfile::parse("[sight]\nunseen = \"maybe\"\n", "p.toml").unwrap_err();
        assert!(e.line == 2 && e.message.contains("sight.unseen"), "{e}");
        let e = PerceptionProfile::parse("[rates\n", "p.toml").unwrap_err();
        assert_eq!(e.line, 1, "{e}");
        let e = PerceptionProfile::parse("\nname = \"a\\u001b]0;x\\u0007\"\n", "p.toml").unwrap_err();
        assert_eq!(e.to_string(), "p.toml:2: `name` contains a control character");
        let e = PerceptionProfile::load("/nonexistent/profile.toml").unwrap_err();
        assert!(e.to_string().contains("/nonexistent/profile.toml") && e.message.contains("vlm-like"), "{e}");
    }

    #[test]
    fn devices_fifos_and_oversized_files_are_refused_before_they_are_read() {
        let e = PerceptionProfile::load("/dev/zero").unwrap_err();
        assert!(matches!(e.source.as_deref(), Some(InputError::NotRegular { .. })), "{e:?}");
        assert_eq!(
            e.to_string(),
            format!(
                "cannot read /dev/zero: not a regular file (a character device); presets are: {}",
                PRESETS.map(|p| p.0).join(", ")
            )
        );
        let dir = std::env::temp_dir().join(format!("vispred-profile-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("pipe.toml");
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        let e = PerceptionProfile::load(fifo.to_str().unwrap()).unwrap_err();
        assert!(e.to_string().contains("pipe.toml: not a regular file (a FIFO)"), "{e}");
        // Valid TOML (comments) just over the cap.
        let big = dir.join("big.toml");
        let line = "# a comment line of a profile that goes on and on\n";
        std::fs::write(&big, line.repeat((Cap::PROFILE.bytes as usize) / line.len() + 1)).unwrap();
        let e = PerceptionProfile::load(big.to_str().unwrap()).unwrap_err();
        assert!(e.to_string().contains("big.toml: larger than the 1 MiB cap for a perception profile"), "{e}");
        std::fs::write(&big, "name = \"small\"\n").unwrap();
        assert_eq!(PerceptionProfile::load(big.to_str().unwrap()).unwrap().name, "small");
    }

    #[test]
    fn rates_grow_with_smallness_and_occlusion() {
        let p = PerceptionProfile::parse(
            "[rates]\ndefault = 0.1\nholding = 0.2\n[difficulty]\nsmall_fraction = 0.1\nsmall_rate = 0.2\noccluded_rate = 0.4\n",
            "p.toml",
        )
        .unwrap();
        let holding = VisualQuery::Relation { rel: Relation::Holding, a: ObjectId(0), b: ObjectId(1), negated: false };
        let red =
            VisualQuery::Property { prop: Property::Colour(vispred_core::Colour::Red), a: ObjectId(0), negated: true };
        assert_eq!(p.rate(&holding, 0.5, 1.0), 0.2);
        assert_eq!(p.rate(&red, 0.5, 1.0), 0.1);
        assert!((p.rate(&red, 0.05, 1.0) - 0.2).abs() < 1e-12);
        assert!((p.rate(&red, 0.5, 0.5) - 0.3).abs() < 1e-12);
        assert_eq!(p.rate(&holding, 0.0, 0.0), 0.8);
    }
}
