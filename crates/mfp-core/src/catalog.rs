//! Shipped models by name, and their model cards.
//!
//! A model name (`eth_ucy_hotel`) stands for the file `<name>.safetensors` in the first of these
//! directories that holds it: `$MFP_WEIGHTS`, `./weights` (the repository root as working
//! directory), and the `weights/` of the repository this crate was built from. Front ends add
//! the models they embed (`default`, `pedestrian`). The model cards are the sections of
//! `weights/README.md` (compiled in), found by a model's SHA-256, so a card follows a model file
//! wherever it is copied.

use std::path::{Path, PathBuf};

use thiserror::Error;

/// `weights/README.md` as it was at build time: the model cards and the evaluation tables.
pub const WEIGHTS_README: &str = include_str!("../../../weights/README.md");

/// The environment variable naming an extra weights directory, searched first.
pub const WEIGHTS_ENV: &str = "MFP_WEIGHTS";

/// Why a model name did not resolve.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CatalogError {
    #[error("`{name}` is neither a model file nor a shipped model name (known names: {}; searched {})", list(.known), list(.searched))]
    UnknownModel {
        name: String,
        known: Vec<String>,
        searched: Vec<String>,
    },
}

fn list(items: &[String]) -> String {
    if items.is_empty() {
        "none".to_string()
    } else {
        items.join(", ")
    }
}

/// True when `s` can be a model name: letters, digits, `_` and `-` only (no path, no extension).
pub fn is_name(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 100
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

/// The directories searched for `<name>.safetensors`, in order (only those that exist).
pub fn weights_dirs() -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = Vec::new();
    if let Some(d) = std::env::var_os(WEIGHTS_ENV).filter(|d| !d.is_empty()) {
        dirs.push(PathBuf::from(d));
    }
    dirs.push(PathBuf::from("weights"));
    dirs.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights"));
    let mut seen: Vec<PathBuf> = Vec::new();
    dirs.retain(|d| {
        let key = d.canonicalize().ok();
        match key {
            Some(k) if !seen.contains(&k) => {
                seen.push(k);
                true
            }
            _ => false,
        }
    });
    dirs
}

/// Every model name found in [`weights_dirs`] (sorted, each once) with the file it stands for.
pub fn list_models() -> Vec<(String, PathBuf)> {
    let mut found: Vec<(String, PathBuf)> = Vec::new();
    for dir in weights_dirs() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let name = path
                .file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| n.strip_suffix(".safetensors"));
            if let Some(name) = name.filter(|n| is_name(n)) {
                if path.is_file() && !found.iter().any(|(n, _)| n == name) {
                    found.push((name.to_string(), path));
                }
            }
        }
    }
    found.sort();
    found
}

/// The file a shipped model name stands for; `embedded` are the names the caller can serve
/// itself (listed in the error, never returned here).
pub fn resolve(name: &str, embedded: &[&str]) -> Result<PathBuf, CatalogError> {
    if is_name(name) {
        for dir in weights_dirs() {
            let path = dir.join(format!("{name}.safetensors"));
            if path.is_file() {
                return Ok(path);
            }
        }
    }
    let mut known: Vec<String> = list_models().into_iter().map(|(n, _)| n).collect();
    for e in embedded {
        if !known.iter().any(|k| k == e) {
            known.push(format!("{e} (embedded)"));
        }
    }
    Err(CatalogError::UnknownModel {
        name: name.to_string(),
        known,
        searched: weights_dirs()
            .iter()
            .map(|d| d.display().to_string())
            .collect(),
    })
}

/// The model card of the model with this SHA-256 (hex), from `weights/README.md`: its section
/// (data, protocol, config, training, licence, hash) followed by its rows of the evaluation
/// tables. `None` for a model without a card (random weights, a model trained elsewhere).
pub fn card_for_hash(hash: &str) -> Option<String> {
    card_in(WEIGHTS_README, hash)
}

/// [`card_for_hash`] over any text laid out as `weights/README.md`.
pub fn card_in(readme: &str, hash: &str) -> Option<String> {
    if hash.len() != 64 || !hash.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    let needle = format!("`{}`", hash.to_ascii_lowercase());
    let sections = sections(readme);
    let (heading, body) = sections
        .iter()
        .find(|(h, b)| h.starts_with("### `") && b.contains(&needle))?;
    let file = heading
        .strip_prefix("### `")
        .and_then(|h| h.split('`').next())
        .unwrap_or_default();
    let mut card = format!("{heading}\n{}", body.trim_end());
    let scores = scores_for(&sections, file);
    if !scores.is_empty() {
        card.push_str("\n\nScores (weights/README.md, generated by training/evaluate.py):\n\n");
        card.push_str(&scores.join("\n"));
    }
    Some(card)
}

/// `(heading, body)` per `#`-heading of a markdown text (the text before the first heading is
/// left out).
fn sections(text: &str) -> Vec<(&str, String)> {
    let mut out: Vec<(&str, String)> = Vec::new();
    for line in text.lines() {
        if line.starts_with('#') {
            out.push((line, String::new()));
        } else if let Some((_, body)) = out.last_mut() {
            // The evaluation block ends at its marker: the text after it is not a card.
            if line.starts_with("<!--") {
                continue;
            }
            body.push_str(line);
            body.push('\n');
        }
    }
    out
}

/// A model's rows of the evaluation tables: the first table of the evaluation subsection whose
/// heading names `file` (the vehicle and pedestrian defaults), else the rows of the held-out
/// scene tables whose split is the scene of a leave-one-out model (`eth_ucy_<scene>`).
fn scores_for(sections: &[(&str, String)], file: &str) -> Vec<String> {
    let named = format!("`{file}`");
    let table = |body: &str| -> Vec<String> {
        body.lines()
            .skip_while(|l| !l.starts_with('|'))
            .take_while(|l| l.starts_with('|'))
            .map(str::to_string)
            .collect()
    };
    if let Some((_, body)) = sections
        .iter()
        .find(|(h, _)| h.starts_with("### ") && !h.starts_with("### `") && h.contains(&named))
    {
        return table(body);
    }
    let Some(scene) = file
        .strip_suffix(".safetensors")
        .and_then(|f| f.strip_prefix("eth_ucy_"))
    else {
        return Vec::new();
    };
    let Some((_, body)) = sections
        .iter()
        .find(|(h, _)| h.starts_with("## Evaluation"))
    else {
        return Vec::new();
    };
    let rows = table(body);
    let cell = format!("| {scene} |");
    let mut out: Vec<String> = rows.iter().take(2).cloned().collect();
    out.extend(rows.iter().filter(|r| r.starts_with(&cell)).cloned());
    if out.len() > 2 {
        out
    } else {
        Vec::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "# weights\nintro\n## Evaluation (x)\n\nHeld out.\n\n| split | m | ADE |\n|---|---|---|\n| a | mfp | 1.0 |\n| b | mfp | 2.0 |\n| a | cv | 3.0 |\n\nmore\n\n### Cars (`cars.safetensors`; 25 steps)\n\n| split | ADE |\n|---|---|\n| test | 0.5 |\n\n| other | table |\n\n## Model cards\n\n### `eth_ucy_a.safetensors`\n- data: A\n- sha256: `aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa`\n\n### `cars.safetensors` (also `default.safetensors`)\n- data: B\n- sha256: `bbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbb`\n\n<!-- end -->\n";

    #[test]
    fn a_card_is_found_by_hash_with_its_scores() {
        let a = card_in(TEXT, &"A".repeat(64)).unwrap();
        assert!(a.starts_with("### `eth_ucy_a.safetensors`\n- data: A\n"));
        assert!(a.contains("| a | mfp | 1.0 |\n| a | cv | 3.0 |"), "{a}");
        assert!(!a.contains("| b |") && !a.contains("data: B"), "{a}");
        let b = card_in(TEXT, &"b".repeat(64)).unwrap();
        assert!(
            b.contains("- data: B") && b.contains("| test | 0.5 |"),
            "{b}"
        );
        assert!(!b.contains("other") && !b.contains("<!--"), "{b}");
        assert_eq!(card_in(TEXT, &"c".repeat(64)), None);
        assert_eq!(card_in(TEXT, "aaaa"), None);
    }

    #[test]
    fn every_shipped_model_has_a_card_naming_its_hash() {
        use sha2::{Digest, Sha256};
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights");
        for name in ["default", "vehicles", "pedestrian", "eth_ucy_hotel"] {
            let bytes = std::fs::read(dir.join(format!("{name}.safetensors"))).unwrap();
            let hash: String = Sha256::digest(&bytes)
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect();
            let card = card_for_hash(&hash).unwrap_or_else(|| panic!("{name}: no card"));
            assert!(
                card.contains(&hash) && card.contains("- data:"),
                "{name}: {card}"
            );
            assert!(card.contains("ML ADE"), "{name}: no scores in {card}");
        }
    }

    #[test]
    fn names_are_plain_words() {
        assert!(is_name("eth_ucy_hotel") && is_name("k-3"));
        for bad in ["", "a/b", "a.safetensors", "../x", "a b"] {
            assert!(!is_name(bad), "{bad}");
        }
    }

    #[test]
    fn an_unknown_name_lists_the_known_ones() {
        let e = resolve("no_such_model", &["default"]).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("no_such_model") && text.contains("eth_ucy_hotel"),
            "{text}"
        );
        let path = resolve("eth_ucy_hotel", &[]).unwrap();
        assert!(path.ends_with("eth_ucy_hotel.safetensors"));
    }
}
