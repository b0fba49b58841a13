//! Tidy tests over the sources: the boundaries ARCHITECTURE.md states,
//! checked so that breaking one fails `cargo test` (rust-analyzer's habit).
//! The sources are read with comments and string literals blanked out, so
//! a doc link or a message is not an import.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::common::repo;

/// The library's layers, lowest first: a module may import only modules of
/// strictly lower layers (so the import graph has no cycle). The binary's
/// `cli` is above them all. ARCHITECTURE.md's table is checked against this.
const LAYERS: [&[&str]; 11] = [
    &["scenario", "table", "plot", "words", "wire"],
    &["model", "muscle"],
    &["reference", "plant", "identify"],
    &["control", "safety", "trace", "error"],
    &["metrics", "output"],
    &["runtime"],
    &["setup"],
    &["record", "validate"],
    &["rig", "study"],
    &["deploy"],
    &["summary"],
];

/// The most lines a function in `src/` may have.
const MAX_FN_LINES: usize = 120;

/// A source file: its path under the repo, its top-level module, and its
/// text with comments and literals blanked (lines kept).
struct Source {
    path: String,
    module: String,
    code: String,
    /// The text as written (comments kept).
    text: String,
}

fn sources() -> Vec<Source> {
    let root = repo("");
    let mut files = vec![];
    walk(&root.join("src"), &mut files);
    walk(&root.join("python/src"), &mut files);
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let rel = p
                .strip_prefix(&root)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            let under = rel.trim_start_matches("src/");
            let top = under.split('/').next().unwrap().trim_end_matches(".rs");
            let module = match top {
                "main" | "cli" => "cli",
                // The Python module (python/src): a front end, as cli is.
                _ if rel.starts_with("python/") => "python",
                other => other,
            }
            .to_string();
            let text = std::fs::read_to_string(&p).unwrap();
            Source {
                path: rel,
                module,
                code: blank(&text),
                text,
            }
        })
        .collect()
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            walk(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `text` with comments, string and char literals replaced by spaces
/// (newlines kept, so line numbers hold).
fn blank(text: &str) -> String {
    let b: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let keep = |c: char| if c == '\n' { '\n' } else { ' ' };
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == '/' && b.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if b[i] == '*' && b.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(keep(b[i]));
                    i += 1;
                }
            }
        } else if c == 'r'
            && matches!(next, Some('"') | Some('#'))
            && (i == 0 || !(b[i - 1].is_alphanumeric() || b[i - 1] == '_'))
        {
            // A raw string r"..." or r#"..."#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if b[j] == '"' && (0..hashes).all(|h| b.get(j + 1 + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            out.extend(b[i..j].iter().map(|&c| keep(c)));
            i = j;
        } else if c == '"' {
            let mut j = i + 1;
            while b[j] != '"' {
                j += if b[j] == '\\' { 2 } else { 1 };
            }
            out.extend(b[i..=j].iter().map(|&c| keep(c)));
            i = j + 1;
        } else if c == '\'' {
            // A char literal ('x', '\n', '\u{..}'), not a lifetime ('a).
            let end = if next == Some('\\') {
                (i + 2..b.len().min(i + 12)).find(|&j| b[j] == '\'')
            } else {
                (b.get(i + 2) == Some(&'\'')).then_some(i + 2)
            };
            match end {
                Some(j) => {
                    out.extend(std::iter::repeat_n(' ', j + 1 - i));
                    i = j + 1;
                }
                None => {
                    out.push(c);
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

/// The top-level modules `code` names as `crate::<module>`.
fn imports(code: &str, prefix: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut rest = code;
    while let Some(i) = rest.find(prefix) {
        let before = rest[..i].chars().next_back();
        rest = &rest[i + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        if !name.is_empty() {
            out.insert(name);
        }
    }
    out
}

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// The module graph: each library module's imports of other modules.
fn graph(src: &[Source]) -> BTreeMap<String, BTreeSet<String>> {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for s in src
        .iter()
        .filter(|s| !["cli", "lib", "python"].contains(&s.module.as_str()))
    {
        let e = g.entry(s.module.clone()).or_default();
        for m in imports(&s.code, "crate::") {
            if m != s.module {
                e.insert(m);
            }
        }
    }
    g
}

#[test]
fn every_module_imports_only_lower_layers() {
    let src = sources();
    let g = graph(&src);
    let mut bad = vec![];
    for (m, deps) in &g {
        let Some(lm) = layer_of(m) else {
            bad.push(format!(
                "module `{m}` is in no layer: add it to LAYERS and ARCHITECTURE.md"
            ));
            continue;
        };
        for d in deps {
            match layer_of(d) {
                Some(ld) if ld < lm => {}
                Some(ld) => bad.push(format!(
                    "`{m}` (layer {lm}) imports `{d}` (layer {ld}): only lower layers"
                )),
                None => bad.push(format!("`{m}` imports `{d}`, which is in no layer")),
            }
        }
    }
    // Every module in the table exists (a stale table is a wrong document).
    for m in LAYERS.iter().flat_map(|l| l.iter()) {
        if !g.contains_key(*m) {
            bad.push(format!("LAYERS names `{m}`, which is not a module of src/"));
        }
    }
    assert!(bad.is_empty(), "{}\ngraph: {g:#?}", bad.join("\n"));
}

#[test]
fn the_specs_import_no_other_module() {
    let src = sources();
    let used: BTreeSet<String> = src
        .iter()
        .filter(|s| s.module == "scenario")
        .flat_map(|s| imports(&s.code, "crate::"))
        .filter(|m| m != "scenario")
        .collect();
    assert!(
        used.is_empty(),
        "scenario/ (the spec structs) must depend on serde and on each other only; it imports {used:?}"
    );
}

#[test]
fn controllers_know_no_physics_engine_and_no_rig() {
    let src = sources();
    let mut bad = vec![];
    for s in src.iter().filter(|s| s.path.starts_with("src/control/")) {
        for word in [
            "rapier3d",
            "parry3d",
            "crate::plant::rapier",
            "RapierPlant",
            "crate::rig",
            "crate::wire",
            "crate::deploy",
            "UdpRig",
            "crate::runtime",
        ] {
            if s.code.contains(word) {
                bad.push(format!("{}: names `{word}`", s.path));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The arguments of the call whose `(` is at `open`, split at top-level
/// commas.
fn call_args(code: &str, open: usize) -> usize {
    let (mut depth, mut commas) = (0i32, 0);
    for c in code[open..].chars() {
        match c {
            '(' | '[' | '{' => depth += 1,
            ')' | ']' | '}' => {
                depth -= 1;
                if depth == 0 {
                    return commas + 1;
                }
            }
            ',' if depth == 1 => commas += 1,
            _ => {}
        }
    }
    commas + 1
}

#[test]
fn only_the_loop_commands_a_backend() {
    // `Actuator::write(&command)` takes one argument (OutDir::write takes
    // two). The loop owns the drives' state; the plants implement write;
    // two files drive simulated plants only, and may never name a rig.
    let simulated_only = [
        (
            "src/rig/emulator/drives.rs",
            "the emulated rig applies the command it received to its own plant",
        ),
        (
            "src/validate/mod.rs",
            "open-loop drives of the analytic and rapier plants, no controller",
        ),
        (
            "src/validate/against.rs",
            "a logged run's torques replayed open loop through a simulated plant",
        ),
    ];
    let src = sources();
    let mut bad = vec![];
    for s in &src {
        for (i, _) in s.code.match_indices(".write(") {
            let open = i + ".write".len();
            if call_args(&s.code, open) != 1 {
                continue;
            }
            let line = s.code[..i].matches('\n').count() + 1;
            let allowed = s.path.starts_with("src/runtime/")
                || s.path.starts_with("src/plant/")
                || simulated_only.iter().any(|(p, _)| *p == s.path);
            if !allowed {
                bad.push(format!(
                    "{}:{line}: writes a command to a backend outside the loop",
                    s.path
                ));
            }
        }
    }
    for (path, why) in simulated_only {
        let s = src.iter().find(|s| s.path == path).unwrap();
        if s.code.contains("UdpRig") || s.code.contains("crate::deploy") {
            bad.push(format!("{path} ({why}) names a rig backend"));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The zero-default rule's finds in `code` (blanked) of `path`, `text` as
/// written: a value looked up in our own tables (`.get`, `.find`,
/// `.position`, `number(...)`, `.find_map`, `.link_box`) that is missing is
/// a bug, not a zero, whether defaulted by `unwrap_or(0` and `map_or(0` or
/// by a match's `_ => 0` arm on a lookup. A statement with a comment (in
/// it or on the line above) that says `tidy: zero is …`, and why, is
/// exempt.
fn zero_defaults(path: &str, code: &str, text: &str) -> Vec<String> {
    const LOOKUPS: [&str; 6] = [
        ".get(",
        ".find(",
        ".position(",
        "number(",
        ".find_map(",
        ".link_box(",
    ];
    let lines: Vec<&str> = text.lines().collect();
    // Lines `first..=last` (1-based) and the one above them.
    let exempt = |first: usize, last: usize| {
        (first.saturating_sub(2)..last)
            .any(|k| lines.get(k).is_some_and(|l| l.contains("tidy: zero is")))
    };
    let line_of = |i: usize| code[..i].matches('\n').count() + 1;
    let mut bad = vec![];
    for pattern in ["unwrap_or(0", "map_or(0"] {
        for (i, _) in code.match_indices(pattern) {
            let start = code[..i].rfind([';', '{', '}']).map_or(0, |j| j + 1);
            let stmt = &code[start..i];
            if LOOKUPS.iter().any(|l| stmt.contains(l)) && !exempt(line_of(start), line_of(i)) {
                bad.push(format!(
                    "{path}:{}: a lookup defaults to 0 ({pattern}…)",
                    line_of(i)
                ));
            }
        }
    }
    // A match on a looked-up key whose catch-all arm is a zero.
    for (i, _) in code.match_indices("_ => 0") {
        let Some(m) = code[..i].rfind("match ") else {
            continue;
        };
        let head = &code[m..code[m..].find('{').map_or(i, |j| m + j)];
        if LOOKUPS.iter().any(|l| head.contains(l)) && !exempt(line_of(m), line_of(i)) {
            bad.push(format!(
                "{path}:{}: a lookup's catch-all arm is 0",
                line_of(i)
            ));
        }
    }
    bad
}

#[test]
fn no_lookup_defaults_to_zero() {
    let src = sources();
    let bad: Vec<String> = src
        .iter()
        .flat_map(|s| zero_defaults(&s.path, &s.code, &s.text))
        .collect();
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    // The rule sees what it is for: planted violations of each form, and
    // python/src among the files scanned.
    for planted in [
        "let x = t.get(k).copied().unwrap_or(0.0);",
        "let x = t.find(k).map_or(0.0, |v| v.x);",
        "let x = match t.get(k) { Some(v) => *v, _ => 0.0 };",
    ] {
        assert_eq!(
            zero_defaults("planted.rs", planted, planted).len(),
            1,
            "{planted}"
        );
    }
    let fine = "let x = a.map_or(0.0, |v| v.x);";
    assert!(zero_defaults("fine.rs", fine, fine).is_empty());
    let (code, said) = (
        "\nlet x = t.get(k).map_or(0.0, |v| v.x);",
        "// tidy: zero is no box, no offset\nlet x = t.get(k).map_or(0.0, |v| v.x);",
    );
    assert!(zero_defaults("said.rs", code, said).is_empty());
    assert!(
        src.iter().any(|s| s.module == "python"),
        "python/src not scanned"
    );
}

/// The module path a file of `src/` is (`src/rig/udp.rs`: `rig/udp`;
/// `src/rig/emulator/mod.rs`: `rig/emulator`), and whether it is a node of
/// the file graph: every file but a top-level room's `mod.rs` (the room's
/// face, which declares and re-exports its files).
fn file_module(path: &str) -> Option<(String, bool)> {
    let p = path.strip_prefix("src/")?.strip_suffix(".rs")?;
    let module = p.strip_suffix("/mod").unwrap_or(p);
    Some((module.to_string(), module.contains('/')))
}

/// Every path `code` names, resolved against the file's module `me` (`a/b`
/// for `src/a/b.rs`, `a/b` for `src/a/b/mod.rs`): from `crate::`, from
/// `super::` (chains climb from `me`), and relative to `me` (`self::x`, or
/// a bare `x::X` where `x` is a child of `me`: a nested room's `mod.rs`
/// naming its own files, `pub use x::X`). A braced group (`use
/// super::{x::X, y}`) gives each of its entries. Each path is its
/// segments (`["rig", "link", "Rejected"]`); a relative path that names no
/// child (`std::fmt`, another crate's) resolves to `me` itself, no edge.
fn named_paths(code: &str, me: &str) -> Vec<Vec<String>> {
    let word = |c: char| c.is_alphanumeric() || c == '_';
    let b: Vec<char> = code.chars().collect();
    let mine: Vec<String> = me.split('/').map(String::from).collect();
    let mut out = vec![];
    let mut i = 0;
    while i < b.len() {
        let at = |i: usize, w: &str| b[i..].iter().take(w.len()).copied().eq(w.chars());
        // A path's first segment: a word after no word, no `::` (a later
        // segment), no `.` (a method's turbofish) and no `$` (a macro's
        // variable); `x:crate::a` is a path after a colon.
        let after = |k: usize, c: char| i >= k && b[i - k] == c;
        let inside = (i > 0 && word(b[i - 1])) || b[i].is_ascii_digit();
        let later = (after(1, ':') && after(2, ':')) || after(1, '.') || after(1, '$');
        let first = word(b[i]) && !inside && !later;
        let name_len = b[i..].iter().take_while(|c| word(**c)).count();
        if !first || !at(i + name_len, "::") {
            i += name_len.max(1);
            continue;
        }
        let mut base = mine.clone();
        if at(i, "crate::") {
            base.clear();
            i += "crate::".len();
        } else if at(i, "self::") {
            i += "self::".len();
        }
        while at(i, "super::") {
            base.pop();
            i += "super::".len();
        }
        i = paths_from(&b, i, base, &mut out);
    }
    out
}

/// The paths from `b[i..]` (segments, or a braced group of them) after
/// `base`, into `out`; the index after them.
fn paths_from(
    b: &[char],
    mut i: usize,
    mut base: Vec<String>,
    out: &mut Vec<Vec<String>>,
) -> usize {
    loop {
        let name: String = b[i..]
            .iter()
            .take_while(|c| c.is_alphanumeric() || **c == '_')
            .collect();
        if !name.is_empty() {
            i += name.len();
            base.push(name);
            if b[i..].starts_with(&[':', ':']) {
                i += 2;
                continue;
            }
            out.push(base);
            return i;
        }
        if b.get(i) == Some(&'{') {
            i += 1;
            loop {
                while b.get(i).is_some_and(|c| c.is_whitespace() || *c == ',') {
                    i += 1;
                }
                match b.get(i) {
                    Some('}') | None => return i + 1,
                    _ => {
                        let before = i;
                        i = paths_from(b, i, base.clone(), out);
                        // `self`, `*` or a rename: skip to the entry's end.
                        while b.get(i).is_some_and(|c| !matches!(c, ',' | '}')) {
                            i += 1;
                        }
                        if i == before {
                            i += 1;
                        }
                    }
                }
            }
        }
        out.push(base);
        return i;
    }
}

/// The file graph inside each room of `src/`: an edge from one file to
/// another of the same top-level room (nested rooms' files included:
/// `rig/emulator`, `rig/emulator/drives`) where the first names a path in
/// the second (`super::x`, `super::super::x`, `crate::room::x`, `self::x`
/// or a bare `x::X` naming a child, grouped or not: [`named_paths`]). A
/// path through a room's re-export (`super::Name` resolved by its
/// `mod.rs`' `pub use`) is not followed. `files` are (path under the
/// repo, blanked code).
fn file_graph(files: &[(&str, &str)]) -> BTreeMap<String, BTreeSet<String>> {
    let modules: BTreeMap<String, bool> =
        files.iter().filter_map(|(p, _)| file_module(p)).collect();
    let mut g = BTreeMap::new();
    for (path, code) in files {
        let Some((me, true)) = file_module(path) else {
            continue;
        };
        let room = me.split('/').next().unwrap_or_default().to_string();
        let mut to = BTreeSet::new();
        for p in named_paths(code, &me) {
            // The longest prefix of the path that is a file: the file it names.
            let file = (1..=p.len())
                .rev()
                .map(|n| p[..n].join("/"))
                .find(|m| modules.contains_key(m));
            if let Some(other) = file {
                let node = modules.get(&other) == Some(&true);
                if node && other != me && other.split('/').next() == Some(room.as_str()) {
                    to.insert(other);
                }
            }
        }
        g.insert(me, to);
    }
    g
}

/// The sets of files that import each other, directly or round a circle.
fn file_circles(g: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    let reach = |from: &String| {
        let (mut seen, mut todo) = (BTreeSet::new(), vec![from.clone()]);
        while let Some(n) = todo.pop() {
            for m in g.get(&n).into_iter().flatten() {
                if seen.insert(m.clone()) {
                    todo.push(m.clone());
                }
            }
        }
        seen
    };
    let reached: BTreeMap<&String, BTreeSet<String>> = g.keys().map(|n| (n, reach(n))).collect();
    let mut circles: Vec<Vec<String>> = vec![];
    for (n, r) in &reached {
        if !r.contains(*n) || circles.iter().any(|c| c.contains(*n)) {
            continue;
        }
        let circle = r
            .iter()
            .filter(|m| reached[m].contains(*n))
            .cloned()
            .collect();
        circles.push(circle);
    }
    circles
}

#[test]
fn no_two_files_of_a_room_import_each_other() {
    let src = sources();
    let files: Vec<(&str, &str)> = src
        .iter()
        .filter(|s| s.path.starts_with("src/"))
        .map(|s| (s.path.as_str(), s.code.as_str()))
        .collect();
    let circles = file_circles(&file_graph(&files));
    assert!(
        circles.is_empty(),
        "files that import each other (move what both need into a third file, or merge them): {circles:?}"
    );
}

#[test]
fn the_file_circle_rule_finds_a_planted_circle() {
    let files = [
        (
            "src/room/a.rs",
            "use super::b::B; fn f() { crate::room::c::g() }",
        ),
        ("src/room/b.rs", "use crate::room::a::A;"),
        ("src/room/c.rs", "use super::d::D; use crate::other::a::X;"),
        ("src/room/d.rs", "use super::super::room::c;"),
        ("src/room/mod.rs", "pub use a::A; pub use b::B;"),
        ("src/other/a.rs", "use crate::room::a::A;"),
    ];
    let g = file_graph(&files);
    assert_eq!(
        g["room/a"],
        BTreeSet::from(["room/b".to_string(), "room/c".to_string()])
    );
    assert!(
        !g.contains_key("room"),
        "a top-level room's mod.rs is no node"
    );
    assert!(g["other/a"].is_empty(), "another room's file is no edge");
    // `super::super::room::c` is `crate::room::c`: c and d import each other.
    assert_eq!(
        file_circles(&g),
        vec![
            vec!["room/a".to_string(), "room/b".to_string()],
            vec!["room/c".to_string(), "room/d".to_string()],
        ]
    );
    // Three files round a circle are one circle.
    let ring = [
        ("src/r/x.rs", "use super::y::Y;"),
        ("src/r/y.rs", "use super::z::Z;"),
        ("src/r/z.rs", "use crate::r::x::X;"),
    ];
    assert_eq!(file_circles(&file_graph(&ring)).len(), 1);
    assert_eq!(file_circles(&file_graph(&ring))[0].len(), 3);
    // A grouped import names every file in it; a nested room's mod.rs is
    // a file of its room, and its own files are too.
    let grouped = [
        ("src/r/p.rs", "use super::{q::Q, n};"),
        ("src/r/q.rs", "use super::{self as r, p::{P, PP}};"),
        ("src/r/n/mod.rs", "mod f; use super::p::P;"),
        ("src/r/n/f.rs", "use super::super::q::Q;"),
        ("src/r/mod.rs", "mod n; mod p; mod q;"),
    ];
    let g = file_graph(&grouped);
    assert_eq!(
        g["r/p"],
        BTreeSet::from(["r/q".to_string(), "r/n".to_string()])
    );
    assert_eq!(g["r/n/f"], BTreeSet::from(["r/q".to_string()]));
    assert_eq!(
        file_circles(&g),
        vec![vec![
            "r/n".to_string(),
            "r/p".to_string(),
            "r/q".to_string()
        ]]
    );
    // A nested room's mod.rs that names its own file (`pub use f::F`,
    // `self::g`) imports it: with the file naming the mod.rs back, a circle.
    // A bare path into another crate, a method's turbofish and a macro's
    // variable are no edge; a path right after a colon is one.
    let nested = [
        (
            "src/r/n/mod.rs",
            "mod f; mod g; mod h; pub use f::F; fn k() { self::g::G; std::fmt::x(); v.h::<T>(); $h::x; }",
        ),
        (
            "src/r/n/f.rs",
            "use super::N; fn k() { nalgebra::Vector2::x(); }",
        ),
        (
            "src/r/n/g.rs",
            "use std::{fs, io::Write}; use toml::Value;",
        ),
        ("src/r/n/h.rs", "fn y(x:super::f::F) {}"),
        ("src/r/mod.rs", "mod n;"),
    ];
    let g = file_graph(&nested);
    assert_eq!(
        g["r/n"],
        BTreeSet::from(["r/n/f".to_string(), "r/n/g".to_string()])
    );
    assert_eq!(g["r/n/f"], BTreeSet::from(["r/n".to_string()]));
    assert!(g["r/n/g"].is_empty(), "{:?}", g["r/n/g"]);
    assert_eq!(g["r/n/h"], BTreeSet::from(["r/n/f".to_string()]));
    assert_eq!(
        file_circles(&g),
        vec![vec!["r/n".to_string(), "r/n/f".to_string()]]
    );
}

/// The Python module is a front end as the CLI is: it builds plants through
/// `setup` and never names the physics engine.
#[test]
fn the_python_module_names_no_physics_engine() {
    let bad: Vec<String> = sources()
        .iter()
        .filter(|s| s.module == "python")
        .filter(|s| {
            ["rapier3d", "parry3d", "plant::rapier"]
                .iter()
                .any(|n| s.code.contains(n))
        })
        .map(|s| s.path.clone())
        .collect();
    assert!(
        bad.is_empty(),
        "python/src names the physics engine: {bad:?}"
    );
}

/// Every function in `src/`: (lines, path, name, first line).
fn functions(src: &[Source]) -> Vec<(usize, String, String, usize)> {
    let mut out = vec![];
    for s in src {
        let lines: Vec<&str> = s.code.lines().collect();
        for (k, l) in lines.iter().enumerate() {
            let t = l.trim_start();
            let t = t
                .strip_prefix("pub(crate) ")
                .or_else(|| t.strip_prefix("pub(super) "))
                .or_else(|| t.strip_prefix("pub "))
                .unwrap_or(t);
            let t = t.strip_prefix("const ").unwrap_or(t);
            let t = t.strip_prefix("unsafe ").unwrap_or(t);
            let Some(rest) = t.strip_prefix("fn ") else {
                continue;
            };
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            let (mut depth, mut started) = (0i32, false);
            let mut end = None;
            'scan: for (e, line) in lines.iter().enumerate().skip(k) {
                for c in line.chars() {
                    match c {
                        '{' => {
                            depth += 1;
                            started = true;
                        }
                        '}' => depth -= 1,
                        ';' if !started => break 'scan,
                        _ => {}
                    }
                    if started && depth == 0 {
                        end = Some(e);
                        break 'scan;
                    }
                }
            }
            if let Some(e) = end {
                out.push((e - k + 1, s.path.clone(), name, k + 1));
            }
        }
    }
    out.sort_by_key(|f| std::cmp::Reverse(f.0));
    out
}

#[test]
fn no_function_is_longer_than_120_lines() {
    let f = functions(&sources());
    let top: Vec<String> = f
        .iter()
        .take(10)
        .map(|(n, p, name, l)| format!("{n:>4}  {p}:{l} {name}"))
        .collect();
    // The longest ten, for whoever reads the test's output.
    println!("longest functions in src/:\n{}", top.join("\n"));
    let long: Vec<String> = f
        .iter()
        .filter(|(n, ..)| *n > MAX_FN_LINES)
        .map(|(n, p, name, l)| format!("{n:>4}  {p}:{l} {name}"))
        .collect();
    assert!(
        long.is_empty(),
        "functions over {MAX_FN_LINES} lines (split them into named steps):\n{}",
        long.join("\n")
    );
    assert!(f.len() > 500, "the scan found only {} functions", f.len());
}

#[test]
fn architecture_md_lists_the_layers_the_test_checks() {
    let doc = std::fs::read_to_string(repo("ARCHITECTURE.md")).unwrap();
    // The rows `| N | `a`, `b` | ... |` of its layer table.
    let mut documented: Vec<(usize, Vec<String>)> = vec![];
    for line in doc.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() < 4 {
            continue;
        }
        let Ok(n) = cells[1].parse::<usize>() else {
            continue;
        };
        let mods: Vec<String> = cells[2]
            .split(',')
            .map(|m| m.trim().trim_matches('`').to_string())
            .collect();
        documented.push((n, mods));
    }
    let want: Vec<(usize, Vec<String>)> = LAYERS
        .iter()
        .enumerate()
        .map(|(n, l)| (n, l.iter().map(|m| m.to_string()).collect()))
        .collect();
    assert_eq!(documented, want, "ARCHITECTURE.md's layer table");
}

#[test]
fn the_blanking_keeps_code_and_drops_text() {
    let code = blank(
        "let a = \"crate::rig\"; // crate::rig\nlet b = 'x'; let c: &'static str = r#\"crate::x\"#; /* crate::y */ crate::z",
    );
    assert_eq!(imports(&code, "crate::"), BTreeSet::from(["z".to_string()]));
    assert_eq!(code.lines().count(), 2);
    assert!(code.contains("&'static str"));
}
