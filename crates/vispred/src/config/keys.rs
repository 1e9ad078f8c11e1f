//! What a setting is: a [`Key`] — name, [`Kind`] (type and range), meaning, and typed access
//! to the field of [`Settings`] it sets — and how values are read from and written as text.
//! The rows themselves are in [`super::table`]; a key's default is never written here or
//! there, it is read from [`Settings::default`] through the key's getter.

use std::time::Duration;

use vispred_plan::HeuristicKind;

use super::settings::Settings;

/// One setting.
#[derive(Clone, Copy)]
pub struct Key {
    pub name: &'static str,
    /// What values it takes: for numbers the range parsing enforces, printed from the same
    /// value, so the documented range is the checked one.
    pub kind: Kind,
    pub doc: &'static str,
    /// The word that leaves an optional setting unset (`never`, `none`), if it is one.
    pub unset: Option<&'static str>,
    /// Reads and writes the setting's field(s).
    pub field: &'static dyn Access,
    /// What else the default is, where one key sets fields with different defaults (the
    /// planning timeout of evaluation and of exploration).
    pub also: Option<fn(&Settings) -> String>,
}

impl std::fmt::Debug for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Key").field("name", &self.name).field("kind", &self.kind).finish_non_exhaustive()
    }
}

impl Key {
    pub const fn new(name: &'static str, kind: Kind, doc: &'static str, field: &'static dyn Access) -> Key {
        Key { name, kind, doc, unset: None, field, also: None }
    }

    /// An optional setting: `word` leaves it unset.
    pub const fn unset_by(self, word: &'static str) -> Key {
        Key { unset: Some(word), ..self }
    }

    pub const fn also(self, also: fn(&Settings) -> String) -> Key {
        Key { also: Some(also), ..self }
    }

    /// The key's value in `s`, as text that setting it to reads back.
    pub fn get(&self, s: &Settings) -> String {
        self.field.show(s, self)
    }

    /// Sets the key in `s` from `text`, checked against its kind.
    pub(crate) fn set(&self, s: &mut Settings, text: &str) -> Result<(), String> {
        self.field.apply(s, self, text)
    }

    /// The values it takes, for people.
    pub fn kind_text(&self) -> String {
        match self.unset {
            Some(word) => format!("{} | {word}", self.kind),
            None => self.kind.to_string(),
        }
    }

    /// The TOML types its values may be written as.
    pub fn toml_types(&self) -> &'static [&'static str] {
        match (self.kind, self.unset.is_some()) {
            (Kind::Int(..), false) => &["integer"],
            (Kind::Int(..), true) => &["integer", "string"],
            (Kind::Secs(_) | Kind::Num(..), false) => &["integer", "float"],
            (Kind::Secs(_) | Kind::Num(..), true) => &["integer", "float", "string"],
            (Kind::Bool, _) => &["boolean"],
            (Kind::Text(t), _) if t.starts_with("list") => &["array"],
            (Kind::Text(_), _) => &["string"],
        }
    }
}

/// The values a setting takes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// A whole number in `[min, max]`.
    Int(u64, u64),
    /// A duration in seconds, `(0, max]`.
    Secs(f64),
    /// A number in `[min, max]`.
    Num(f64, f64),
    Bool,
    /// Anything else (a choice, a list), described for people; its own parser checks it.
    Text(&'static str),
}

impl std::fmt::Display for Kind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Kind::Int(min, max) => write!(f, "integer in {min}..={max}"),
            Kind::Secs(max) => write!(f, "seconds in (0, {max}]"),
            Kind::Num(min, max) => write!(f, "number in [{min}, {max}]"),
            Kind::Bool => write!(f, "true | false"),
            Kind::Text(t) => write!(f, "{t}"),
        }
    }
}

/// How a key reads and writes [`Settings`] (object-safe, so the table can hold rows of every
/// value type).
pub trait Access: Sync {
    fn show(&self, s: &Settings, key: &Key) -> String;
    fn apply(&self, s: &mut Settings, key: &Key, text: &str) -> Result<(), String>;
}

/// Typed access to a setting's field(s): `get` reads the value, `set` writes it (to every
/// field the key sets).
pub struct Field<T> {
    pub get: fn(&Settings) -> T,
    pub set: fn(&mut Settings, T),
}

impl<T: Value> Access for Field<T> {
    fn show(&self, s: &Settings, key: &Key) -> String {
        (self.get)(s).show(key)
    }

    fn apply(&self, s: &mut Settings, key: &Key, text: &str) -> Result<(), String> {
        let v = T::parse(key, text)?;
        (self.set)(s, v);
        Ok(())
    }
}

/// Access for settings whose text has its own rules (lists, choices checked against a list).
pub struct Custom {
    pub get: fn(&Settings) -> String,
    pub set: fn(&mut Settings, &str) -> Result<(), String>,
}

impl Access for Custom {
    fn show(&self, s: &Settings, _: &Key) -> String {
        (self.get)(s)
    }

    fn apply(&self, s: &mut Settings, _: &Key, text: &str) -> Result<(), String> {
        (self.set)(s, text)
    }
}

/// A type a setting holds, read and written as text in the key's range.
pub trait Value: Sized {
    fn parse(key: &Key, text: &str) -> Result<Self, String>;
    fn show(&self, key: &Key) -> String;
}

/// `value` as a whole number in the range of `key`.
pub(crate) fn whole(key: &Key, value: &str) -> Result<u64, String> {
    let Kind::Int(min, max) = key.kind else { return Err(format!("`{}` is not an integer setting", key.name)) };
    value
        .parse::<u64>()
        .ok()
        .filter(|n| (min..=max).contains(n))
        .ok_or_else(|| format!("must be a whole number in {min}..={max}"))
}

macro_rules! whole_value {
    ($($ty:ty),+) => {
        $(impl Value for $ty {
            fn parse(key: &Key, text: &str) -> Result<Self, String> {
                // The table's ranges fit the field's type (a test sets every key to its maximum).
                whole(key, text).and_then(|n| <$ty>::try_from(n).map_err(|_| format!("{n} is too large")))
            }
            fn show(&self, _: &Key) -> String {
                self.to_string()
            }
        })+
    };
}
whole_value!(u32, u64, usize);

impl Value for f64 {
    fn parse(key: &Key, text: &str) -> Result<Self, String> {
        let Kind::Num(min, max) = key.kind else { return Err(format!("`{}` is not a number setting", key.name)) };
        text.parse::<f64>().ok().filter(|x| (min..=max).contains(x)).ok_or_else(|| match key.unset {
            Some(word) => format!("must be a number in [{min}, {max}] or `{word}`"),
            None => format!("must be a number in [{min}, {max}]"),
        })
    }
    fn show(&self, _: &Key) -> String {
        self.to_string()
    }
}

/// Checked before it becomes a `Duration`, which panics on values it cannot hold.
impl Value for Duration {
    fn parse(key: &Key, text: &str) -> Result<Self, String> {
        let Kind::Secs(max) = key.kind else { return Err(format!("`{}` is not a duration setting", key.name)) };
        text.parse::<f64>()
            .ok()
            .filter(|s| *s > 0.0 && *s <= max)
            .map(Duration::from_secs_f64)
            .ok_or_else(|| format!("must be a number of seconds in (0, {max}]"))
    }
    fn show(&self, _: &Key) -> String {
        self.as_secs_f64().to_string()
    }
}

impl Value for bool {
    fn parse(_: &Key, text: &str) -> Result<Self, String> {
        text.parse::<bool>().map_err(|_| "must be `true` or `false`".to_string())
    }
    fn show(&self, _: &Key) -> String {
        self.to_string()
    }
}

impl Value for HeuristicKind {
    fn parse(_: &Key, text: &str) -> Result<Self, String> {
        text.parse().map_err(|e| format!("{e}"))
    }
    fn show(&self, _: &Key) -> String {
        self.to_string()
    }
}

/// An optional setting: the key's `unset` word, or a value.
impl<T: Value> Value for Option<T> {
    fn parse(key: &Key, text: &str) -> Result<Self, String> {
        match key.unset {
            Some(word) if text == word => Ok(None),
            _ => T::parse(key, text).map(Some),
        }
    }
    fn show(&self, key: &Key) -> String {
        match self {
            Some(v) => v.show(key),
            None => key.unset.unwrap_or("none").to_string(),
        }
    }
}

/// The setting called `name`.
pub fn find(name: &str) -> Option<&'static Key> {
    super::table::KEYS.iter().find(|k| k.name == name)
}

/// The known key nearest to `name` (for "did you mean").
pub fn nearest(name: &str) -> Option<&'static str> {
    closest(name, super::table::KEYS.iter().map(|k| k.name))
}

/// The one of `known` nearest to `name` in edit distance, if it is near enough to be what
/// was meant (at most 3 edits, and fewer than `name` has characters), for "did you mean".
pub fn closest<'a>(name: &str, known: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    known
        .into_iter()
        .map(|k| (edit_distance(k, name), k))
        .filter(|(d, _)| *d <= 3 && *d < name.chars().count())
        .min()
        .map(|(_, n)| n)
}

/// ` (did you mean `x`?)` when one of `known` is near `name`, else nothing.
pub fn did_you_mean<'a>(name: &str, known: impl IntoIterator<Item = &'a str>) -> String {
    closest(name, known).map(|n| format!(" (did you mean `{n}`?)")).unwrap_or_default()
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}
