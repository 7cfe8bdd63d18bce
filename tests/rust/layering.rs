//! The layering of grasp-core written in `ARCHITECTURE.md`, held by the code.
//!
//! `ARCHITECTURE.md` lists grasp-core's top-level modules as a numbered list, bottom first,
//! under its "Layering" heading. A module may import only from modules listed before it;
//! importing from itself is fine, from a module at or above its own place is not. This test
//! reads that list and every `.rs` file under `crates/grasp-core/src/`, finds each path that
//! leaves the file's own top-level module (`crate::X`, `crate::{X, ..}`, and `super::` chains
//! that climb to the crate root), and fails naming the file, the line and the two modules of
//! every import that breaks the order. Comments (doc links included) and string literals are
//! not imports and are skipped.
//!
//! It also holds two rules that keep tooling out of the runtime crate: grasp-core's
//! `Cargo.toml` depends on none of `grasp-tools`, `grasp-fuzz-checks`, `grasp-gripper-server`
//! and tokio (the server's transport stays in its own crate), and no file or folder
//! under `crates/grasp-core/src` is named like a benchmark, a validation report or a fuzz body.

use std::collections::BTreeSet;
use std::fmt;
use std::path::{Path, PathBuf};

/// The repository root (this crate lives in `crates/grasp-core`).
fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Crates the runtime crate must not depend on: the tooling, and the network server of the
/// simulated gripper with its async runtime (the device logic it serves is grasp-core's).
const TOOLING_CRATES: [&str; 5] = [
    "grasp-tools",
    "grasp-fuzz-checks",
    "grasp-gripper-server",
    "tokio",
    "tokio-modbus",
];

/// Name fragments of tooling files (benchmarks, validation reports, fuzz bodies).
const TOOLING_NAME_FRAGMENTS: [&str; 3] = ["bench", "validat", "fuzz"];

/// One problem found, as the failure message prints it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
enum Violation {
    /// `from` (in `file` at `line`) imports from `to`, which is not below it.
    Import {
        file: String,
        line: usize,
        from: String,
        from_layer: usize,
        to: String,
        to_layer: usize,
    },
    /// A top-level module that the layering list does not name.
    Unlisted { module: String, file: String },
    /// A module that the layering list names but the crate does not have.
    Missing { module: String },
    /// A file or folder named like tooling.
    ToolingName { file: String },
    /// A dependency of grasp-core on a tooling crate.
    ToolingDependency { line: usize, text: String },
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Violation::Import {
                file,
                line,
                from,
                from_layer,
                to,
                to_layer,
            } => write!(
                f,
                "{file}:{line}: `{from}` (layer {from_layer}) imports from `{to}` (layer \
                 {to_layer}), which is not below it"
            ),
            Violation::Unlisted { module, file } => write!(
                f,
                "{file}: module `{module}` is not in ARCHITECTURE.md's layering list"
            ),
            Violation::Missing { module } => write!(
                f,
                "ARCHITECTURE.md's layering list names `{module}`, which grasp-core does not have"
            ),
            Violation::ToolingName { file } => write!(
                f,
                "{file}: named like tooling (benchmark, validation or fuzz), which belongs \
                 outside grasp-core"
            ),
            Violation::ToolingDependency { line, text } => write!(
                f,
                "crates/grasp-core/Cargo.toml:{line}: depends on a tooling crate: {text}"
            ),
        }
    }
}

/// The modules of the numbered list under the "Layering" heading, bottom first: the first
/// backticked name of each item.
fn parse_layering(markdown: &str) -> Result<Vec<String>, String> {
    let mut in_section = false;
    let mut layers = Vec::new();
    for line in markdown.lines() {
        if line.starts_with('#') {
            if in_section {
                break;
            }
            in_section = line.to_lowercase().contains("layering");
            continue;
        }
        if !in_section {
            continue;
        }
        let item = line.trim_start();
        let digits = item.bytes().take_while(u8::is_ascii_digit).count();
        if digits == 0 || !item[digits..].starts_with(". ") {
            continue;
        }
        let name = item[digits..]
            .split('`')
            .nth(1)
            .filter(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_lowercase() || b == b'_'))
            .ok_or_else(|| format!("layering item without a `module` name: {line:?}"))?;
        if layers.iter().any(|l| l == name) {
            return Err(format!("layering list names `{name}` twice"));
        }
        layers.push(name.to_string());
    }
    if layers.is_empty() {
        return Err("no numbered list under a \"Layering\" heading".into());
    }
    Ok(layers)
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Ident(String),
    PathSep,
    Open,
    Close,
    Punct(char),
}

/// Rust tokens with their line numbers, without comments, string, byte-string and character
/// literals (lifetimes are kept apart from character literals).
fn tokens(source: &str) -> Vec<(Token, usize)> {
    let chars: Vec<char> = source.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line) = (0, 1);
    let at = |k: usize| chars.get(k).copied().unwrap_or('\0');
    while i < chars.len() {
        let c = chars[i];
        if c == '\n' {
            line += 1;
            i += 1;
        } else if c.is_whitespace() {
            i += 1;
        } else if c == '/' && at(i + 1) == '/' {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            while i < chars.len() {
                if chars[i] == '/' && at(i + 1) == '*' {
                    depth += 1;
                    i += 2;
                } else if chars[i] == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    if chars[i] == '\n' {
                        line += 1;
                    }
                    i += 1;
                }
            }
        } else if c == '"' || ((c == 'b' || c == 'r') && starts_string(&chars, i)) {
            // Raw strings: r"..", r#".."#, br#".."#; others end at an unescaped quote.
            let mut k = i;
            if at(k) == 'b' {
                k += 1;
            }
            let raw = at(k) == 'r';
            let mut hashes = 0;
            if raw {
                k += 1;
                while at(k) == '#' {
                    hashes += 1;
                    k += 1;
                }
            }
            k += 1; // the opening quote
            loop {
                match chars.get(k) {
                    None => break,
                    Some('\n') => line += 1,
                    Some('\\') if !raw => {
                        k += 1;
                        if at(k) == '\n' {
                            line += 1;
                        }
                    }
                    Some('"') if (1..=hashes).all(|h| at(k + h) == '#') => {
                        k += 1 + hashes;
                        break;
                    }
                    _ => {}
                }
                k += 1;
            }
            i = k;
        } else if c == '\'' {
            // A character literal ('x', '\n', '\u{..}') or a lifetime ('a).
            if at(i + 1) == '\\' {
                let mut k = i + 3;
                while k < chars.len() && chars[k] != '\'' {
                    k += 1;
                }
                i = k + 1;
            } else if at(i + 2) == '\'' {
                i += 3;
            } else {
                i += 1;
            }
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push((Token::Ident(chars[start..i].iter().collect()), line));
        } else if c == ':' && at(i + 1) == ':' {
            out.push((Token::PathSep, line));
            i += 2;
        } else {
            out.push((
                match c {
                    '{' => Token::Open,
                    '}' => Token::Close,
                    _ => Token::Punct(c),
                },
                line,
            ));
            i += 1;
        }
    }
    out
}

/// Whether a `b` or `r` at `i` opens a (byte, raw) string literal rather than an identifier.
fn starts_string(chars: &[char], i: usize) -> bool {
    if i > 0 && (chars[i - 1].is_alphanumeric() || chars[i - 1] == '_') {
        return false;
    }
    let mut k = i;
    if chars.get(k) == Some(&'b') {
        k += 1;
    }
    if chars.get(k) == Some(&'r') {
        k += 1;
        while chars.get(k) == Some(&'#') {
            k += 1;
        }
    }
    k > i && chars.get(k) == Some(&'"')
}

/// One path of a source file that names a top-level module of the crate.
#[derive(Debug, Clone, PartialEq)]
struct Import {
    line: usize,
    module: String,
}

/// The top-level modules that the paths of one file name. `depth` is how many modules deep
/// the file itself is below the crate root (`x.rs` and `x/mod.rs`: 1, `x/y.rs`: 2, ...).
fn imports(source: &str, depth: usize) -> Vec<Import> {
    let toks = tokens(source);
    let ident = |k: usize| match toks.get(k) {
        Some((Token::Ident(s), _)) => Some(s.as_str()),
        _ => None,
    };
    let is = |k: usize, t: &Token| toks.get(k).map(|(x, _)| x) == Some(t);
    let mut found = Vec::new();
    // Inline `mod name { .. }` blocks add depth: the brace depths at which they opened.
    let (mut braces, mut inline_mods) = (0usize, Vec::<usize>::new());
    for k in 0..toks.len() {
        match &toks[k].0 {
            Token::Open => {
                braces += 1;
                if k >= 2 && ident(k - 2) == Some("mod") && ident(k - 1).is_some() {
                    inline_mods.push(braces);
                }
            }
            Token::Close => {
                if inline_mods.last() == Some(&braces) {
                    inline_mods.pop();
                }
                braces = braces.saturating_sub(1);
            }
            _ => {}
        }
        let starts_path = k == 0 || !is(k - 1, &Token::PathSep);
        if !starts_path {
            continue;
        }
        // Where the path reaches the crate root: the token after `crate ::`, or after
        // enough `super ::` to climb out of the file's module and its inline modules.
        let root_end = match ident(k) {
            Some("crate") if is(k + 1, &Token::PathSep) => Some(k + 2),
            Some("super") => {
                let mut supers = 0;
                let mut j = k;
                while ident(j) == Some("super") && is(j + 1, &Token::PathSep) {
                    supers += 1;
                    j += 2;
                }
                (supers > 0 && supers == depth + inline_mods.len()).then_some(j)
            }
            _ => None,
        };
        let Some(j) = root_end else { continue };
        let line = toks[k].1;
        if let Some(name) = ident(j) {
            found.push(Import {
                line,
                module: name.to_string(),
            });
        } else if is(j, &Token::Open) {
            // `crate::{a::b, c, d::{e, f}}`: the first name of each top-level item.
            let (mut nesting, mut expect_item) = (0usize, true);
            for (tok, tok_line) in &toks[j..] {
                match tok {
                    Token::Open => {
                        nesting += 1;
                        expect_item = nesting == 1;
                    }
                    Token::Close => {
                        nesting -= 1;
                        if nesting == 0 {
                            break;
                        }
                    }
                    Token::Punct(',') if nesting == 1 => expect_item = true,
                    Token::Ident(name) if expect_item && nesting == 1 => {
                        found.push(Import {
                            line: *tok_line,
                            module: name.clone(),
                        });
                        expect_item = false;
                    }
                    _ => expect_item = false,
                }
            }
        }
    }
    found
}

/// A source file by its path under `src/` (with `/` separators) and its text.
struct SourceFile {
    path: String,
    text: String,
}

/// The top-level module a file belongs to (`None` for `lib.rs`) and its module depth.
fn module_of(path: &str) -> (Option<String>, usize) {
    let parts: Vec<&str> = path.split('/').collect();
    if parts == ["lib.rs"] {
        return (None, 0);
    }
    let module = parts[0].trim_end_matches(".rs").to_string();
    let last = parts[parts.len() - 1];
    let depth = if last == "mod.rs" {
        parts.len() - 1
    } else {
        parts.len()
    };
    (Some(module), depth)
}

/// Every layering problem of a set of source files against `layers` (bottom first).
fn check_sources(layers: &[String], files: &[SourceFile]) -> Vec<Violation> {
    let layer_of = |m: &str| layers.iter().position(|l| l == m).map(|p| p + 1);
    let mut violations = BTreeSet::new();
    let mut modules = BTreeSet::new();
    for file in files {
        let shown = format!("crates/grasp-core/src/{}", file.path);
        let lower = file.path.to_lowercase();
        if lower
            .split('/')
            .any(|part| TOOLING_NAME_FRAGMENTS.iter().any(|f| part.contains(f)))
        {
            violations.insert(Violation::ToolingName {
                file: shown.clone(),
            });
        }
        let (Some(module), depth) = module_of(&file.path) else {
            continue;
        };
        modules.insert(module.clone());
        let Some(from_layer) = layer_of(&module) else {
            violations.insert(Violation::Unlisted {
                module: module.clone(),
                file: shown,
            });
            continue;
        };
        for import in imports(&file.text, depth) {
            if import.module == module {
                continue;
            }
            // Names at the crate root that are not listed modules (none today) carry no
            // layer; an unlisted module is reported where it is defined.
            let Some(to_layer) = layer_of(&import.module) else {
                continue;
            };
            if to_layer >= from_layer {
                violations.insert(Violation::Import {
                    file: shown.clone(),
                    line: import.line,
                    from: module.clone(),
                    from_layer,
                    to: import.module,
                    to_layer,
                });
            }
        }
    }
    for layer in layers {
        if !modules.contains(layer) {
            violations.insert(Violation::Missing {
                module: layer.clone(),
            });
        }
    }
    violations.into_iter().collect()
}

/// Dependencies of a manifest on the tooling crates, in any dependency table.
fn check_manifest(toml: &str) -> Vec<Violation> {
    let mut violations = Vec::new();
    let mut in_dependencies = false;
    for (n, raw) in toml.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.starts_with('[') {
            let header = line.trim_matches(|c| c == '[' || c == ']');
            // `[dependencies]`, `[dev-dependencies]`, `[target.'..'.build-dependencies]`, or a
            // table of one dependency such as `[dependencies.grasp-tools]`.
            let table = header.rsplit('.').next().unwrap_or(header);
            in_dependencies = table.ends_with("dependencies");
            let named = header
                .split('.')
                .any(|part| TOOLING_CRATES.contains(&part.trim()));
            if header.contains("dependencies") && named {
                violations.push(Violation::ToolingDependency {
                    line: n + 1,
                    text: raw.trim().to_string(),
                });
            }
            continue;
        }
        if !in_dependencies {
            continue;
        }
        let key = line
            .split(['=', '.'])
            .next()
            .unwrap_or("")
            .trim()
            .trim_matches('"');
        let renamed = line.contains("package") && TOOLING_CRATES.iter().any(|c| line.contains(c));
        if TOOLING_CRATES.contains(&key) || renamed {
            violations.push(Violation::ToolingDependency {
                line: n + 1,
                text: raw.trim().to_string(),
            });
        }
    }
    violations
}

/// Every `.rs` file under `dir`, with its path relative to `root` in `/` form, sorted.
fn source_files(root: &Path, dir: &Path, out: &mut Vec<SourceFile>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("read {}: {e}", dir.display()))
        .map(|entry| entry.expect("directory entry").path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            source_files(root, &path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let relative = path.strip_prefix(root).expect("under the source root");
            let parts: Vec<String> = relative
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            out.push(SourceFile {
                path: parts.join("/"),
                text: std::fs::read_to_string(&path)
                    .unwrap_or_else(|e| panic!("read {}: {e}", path.display())),
            });
        }
    }
}

fn report(violations: &[Violation]) -> String {
    violations
        .iter()
        .map(|v| format!("  {v}\n"))
        .collect::<String>()
}

#[test]
fn grasp_core_keeps_the_layering_of_architecture_md() {
    let root = repo_root();
    let architecture = std::fs::read_to_string(root.join("ARCHITECTURE.md"))
        .expect("ARCHITECTURE.md at the repository root");
    let layers = parse_layering(&architecture).unwrap_or_else(|e| panic!("ARCHITECTURE.md: {e}"));
    let src = root.join("crates/grasp-core/src");
    let mut files = Vec::new();
    source_files(&src, &src, &mut files);
    assert!(
        files.iter().any(|f| f.path == "lib.rs") && files.len() > 20,
        "grasp-core's sources not found under {}",
        src.display()
    );
    let mut violations = check_sources(&layers, &files);
    let manifest = std::fs::read_to_string(root.join("crates/grasp-core/Cargo.toml"))
        .expect("grasp-core's Cargo.toml");
    violations.extend(check_manifest(&manifest));
    assert!(
        violations.is_empty(),
        "grasp-core breaks the layering of ARCHITECTURE.md ({}):\n{}",
        layers.join(" < "),
        report(&violations)
    );
}

// The checker itself, on small in-memory examples: each of these would pass if the checker
// found nothing.

const EXAMPLE_ARCHITECTURE: &str = "\
# Example

## Layering

Bottom first.

1. `arm` - kinematics
2. `objects`
3. `sim` - imports `arm` and `objects`

## Where to add things

1. `sim` again, but outside the list.
";

fn example(path: &str, text: &str) -> SourceFile {
    SourceFile {
        path: path.into(),
        text: text.into(),
    }
}

fn example_layers() -> Vec<String> {
    parse_layering(EXAMPLE_ARCHITECTURE).unwrap()
}

#[test]
fn the_layering_list_is_read_from_its_section_only() {
    assert_eq!(example_layers(), ["arm", "objects", "sim"]);
    assert!(parse_layering("# No list here\n").is_err());
    assert!(parse_layering("## Layering\n1. `arm`\n2. `arm`\n").is_err());
}

#[test]
fn an_upward_import_is_reported_with_file_line_and_both_modules() {
    let files = [
        example("lib.rs", "pub mod arm;\npub mod objects;\npub mod sim;\n"),
        example("arm/mod.rs", "//! Kinematics.\npub fn solve() {}\n"),
        example(
            "sim/mod.rs",
            "use crate::arm::solve;\nuse crate::objects::Shape;\n",
        ),
        example(
            "objects/decompose.rs",
            "use super::Shape;\n\nfn f() {\n    let s = crate::sim::world::panic_text(&p);\n}\n",
        ),
    ];
    let violations = check_sources(&example_layers(), &files);
    assert_eq!(
        violations,
        [Violation::Import {
            file: "crates/grasp-core/src/objects/decompose.rs".into(),
            line: 4,
            from: "objects".into(),
            from_layer: 2,
            to: "sim".into(),
            to_layer: 3,
        }]
    );
    let message = violations[0].to_string();
    assert!(
        message.contains("objects/decompose.rs:4")
            && message.contains("`objects`")
            && message.contains("`sim`"),
        "{message}"
    );
}

#[test]
fn grouped_imports_super_chains_and_inline_modules_are_resolved() {
    let source = r#"
use crate::{arm::solve, sim};
mod tests {
    use super::*;
    use super::super::super::objects::Shape;
}
"#;
    let found: Vec<(usize, String)> = imports(source, 2)
        .into_iter()
        .map(|i| (i.line, i.module))
        .collect();
    assert_eq!(
        found,
        [
            (2, "arm".to_string()),
            (2, "sim".to_string()),
            (5, "objects".to_string())
        ]
    );
    // Two `super` from a file two deep leave it at the crate root; one stays inside.
    assert_eq!(imports("use super::super::sim::World;", 2)[0].module, "sim");
    assert!(imports("use super::world::World;", 2).is_empty());
    // The module itself is fine; a module listed higher is not.
    let files = [
        example("objects/mod.rs", "use crate::objects::x;\n"),
        example("arm/mod.rs", "use crate::objects::Shape;\n"),
        example("sim/mod.rs", ""),
    ];
    let violations = check_sources(&example_layers(), &files);
    assert_eq!(violations.len(), 1, "{}", report(&violations));
    assert!(
        matches!(&violations[0], Violation::Import { from, to, .. } if from == "arm" && to == "objects")
    );
}

#[test]
fn comments_strings_and_lifetimes_are_not_imports() {
    let source = r####"
//! See [`crate::sim::World`].
/// Also [`crate::sim`].
/* crate::sim::x /* nested crate::sim */ */
fn f<'a>(x: &'a str) -> char {
    let _ = "crate::sim::World";
    let _ = r#"crate::sim "quoted" crate::sim"#;
    let _ = b"crate::sim";
    let _ = '"';
    let _ = '\'';
    'x'
}
pub(crate) fn g() {}
"####;
    let found = imports(source, 1);
    assert!(found.is_empty(), "{found:?}");
}

#[test]
fn unlisted_and_missing_modules_and_tooling_names_are_reported() {
    let files = [
        example("arm/mod.rs", ""),
        example("arm/benchmark.rs", ""),
        example("objects/mod.rs", ""),
        example("fuzz_checks.rs", "use crate::arm::x;\n"),
    ];
    let violations = check_sources(&example_layers(), &files);
    let shown: Vec<String> = violations.iter().map(|v| v.to_string()).collect();
    assert_eq!(violations.len(), 4, "{shown:#?}");
    assert!(violations.contains(&Violation::ToolingName {
        file: "crates/grasp-core/src/arm/benchmark.rs".into()
    }));
    assert!(violations.contains(&Violation::ToolingName {
        file: "crates/grasp-core/src/fuzz_checks.rs".into()
    }));
    assert!(violations.contains(&Violation::Unlisted {
        module: "fuzz_checks".into(),
        file: "crates/grasp-core/src/fuzz_checks.rs".into()
    }));
    assert!(violations.contains(&Violation::Missing {
        module: "sim".into()
    }));
}

#[test]
fn a_dependency_on_tooling_is_reported_in_every_dependency_table() {
    let clean = "[package]\nname = \"grasp-core\"\n# grasp-tools depends on us, not the reverse\n\
                 [dependencies]\nnalgebra.workspace = true\n[[test]]\nname = \"grasp-tools\"\n";
    assert!(check_manifest(clean).is_empty());
    for (manifest, line) in [
        ("[dependencies]\ngrasp-tools.workspace = true\n", 2),
        (
            "[dev-dependencies]\ngrasp-fuzz-checks = { path = \"../x\" }\n",
            2,
        ),
        (
            "[dependencies]\ntools = { package = \"grasp-tools\", path = \"../t\" }\n",
            2,
        ),
        (
            "[target.'cfg(unix)'.dependencies]\n\"grasp-tools\" = \"0.1\"\n",
            2,
        ),
        ("[dependencies.grasp-fuzz-checks]\npath = \"../f\"\n", 1),
        ("[dependencies]\ntokio = { version = \"1\" }\n", 2),
        ("[dependencies]\ngrasp-gripper-server.workspace = true\n", 2),
    ] {
        let violations = check_manifest(manifest);
        assert_eq!(violations.len(), 1, "{manifest}");
        assert!(
            matches!(&violations[0], Violation::ToolingDependency { line: l, .. } if *l == line),
            "{manifest}: {violations:?}"
        );
    }
}
