//! The text a scenario was read from, and where a key or a table header
//! sits in it, for the line of an error.

/// The text a scenario was read from. It is carried for the lines of
/// errors only and is no part of what the scenario is: two scenarios with
/// the same settings are equal whatever their files' comments and layout.
#[derive(Clone, Default)]
pub struct SourceText(pub(super) Option<std::sync::Arc<str>>);

impl SourceText {
    /// The text, if the scenario was read from one.
    pub fn get(&self) -> Option<&str> {
        self.0.as_deref()
    }
}

impl PartialEq for SourceText {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for SourceText {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.get() {
            Some(text) => write!(f, "SourceText({} bytes)", text.len()),
            None => f.write_str("SourceText(unset)"),
        }
    }
}

/// The 1-based line of the dotted key `field` (`a.b[1]` → key `b` under
/// `[a]`) in TOML text, found by its last key name after its table header;
/// `None` when it cannot be told.
pub(super) fn key_line(text: &str, field: &str) -> Option<usize> {
    let path = field.split('[').next()?;
    let (table, key) = path.rsplit_once('.').unwrap_or(("", path));
    let mut in_table = table.is_empty();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.starts_with('[') {
            in_table = l.trim_matches(|c| c == '[' || c == ']').trim() == table;
            continue;
        }
        let name = l.split('=').next().map(str::trim);
        if in_table && l.contains('=') && name == Some(key) {
            return Some(i + 1);
        }
    }
    None
}

/// The 1-based line of the table header `[field]` in TOML text.
pub(super) fn header_line(text: &str, field: &str) -> Option<usize> {
    text.lines()
        .position(|l| {
            l.trim().trim_matches(|c| c == '[' || c == ']').trim() == field
                && l.trim().starts_with('[')
        })
        .map(|i| i + 1)
}
