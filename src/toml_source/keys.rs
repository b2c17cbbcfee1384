//! Key paths of a TOML text for the messages of the scene and fabric parsers: which key
//! (`object[1].fabric.eta`) and line a byte offset of an error lies at, read from the spans
//! `toml_edit` keeps for every key and value of the parsed document.

use std::ops::Range;

/// 1-based line of byte `offset` in `text`.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    let offset = offset.min(text.len());
    text.as_bytes()[..offset]
        .iter()
        .filter(|b| **b == b'\n')
        .count()
        + 1
}

/// Where each key, array element and table header of a TOML document starts, with its
/// dotted path (`object[1].fabric.eta`, arrays counted from 0), in text order. Read from
/// `toml_edit`'s spans of the parsed document; `None` when `text` is not valid TOML.
fn key_starts(text: &str) -> Option<Vec<(usize, String)>> {
    let doc = toml_edit::ImDocument::parse(text).ok()?;
    let mut out = Vec::new();
    walk_table(doc.as_table(), "", &mut out);
    out.sort_by_key(|(start, _)| *start);
    Some(out)
}

fn join_key(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn walk_table(table: &toml_edit::Table, path: &str, out: &mut Vec<(usize, String)>) {
    if let Some(span) = table.span() {
        out.push((span.start, path.to_string()));
    }
    for (name, _) in table.iter() {
        let Some((key, item)) = table.get_key_value(name) else {
            continue;
        };
        let child = join_key(path, key.get());
        if let Some(span) = key.span().or_else(|| item.span()) {
            out.push((span.start, child.clone()));
        }
        match item {
            toml_edit::Item::Table(t) => walk_table(t, &child, out),
            toml_edit::Item::ArrayOfTables(a) => {
                for (i, t) in a.iter().enumerate() {
                    walk_table(t, &format!("{child}[{i}]"), out);
                }
            }
            toml_edit::Item::Value(v) => walk_value(v, &child, out),
            toml_edit::Item::None => {}
        }
    }
}

fn walk_value(value: &toml_edit::Value, path: &str, out: &mut Vec<(usize, String)>) {
    match value {
        toml_edit::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                let child = format!("{path}[{i}]");
                if let Some(span) = v.span() {
                    out.push((span.start, child.clone()));
                }
                walk_value(v, &child, out);
            }
        }
        toml_edit::Value::InlineTable(t) => {
            for (name, _) in t.iter() {
                let Some((key, toml_edit::Item::Value(v))) = t.get_key_value(name) else {
                    continue;
                };
                let child = join_key(path, key.get());
                if let Some(span) = key.span().or_else(|| v.span()) {
                    out.push((span.start, child.clone()));
                }
                walk_value(v, &child, out);
            }
        }
        _ => {}
    }
}

/// The path of the last key, array element or table header that starts at or before byte
/// `offset` of `starts` ([`key_starts`]); empty when none does.
fn last_key_before(starts: &[(usize, String)], offset: usize) -> String {
    starts
        .iter()
        .rev()
        .find(|(start, _)| *start <= offset)
        .map(|(_, path)| path.clone())
        .unwrap_or_default()
}

/// The dotted key path (`object[1].fabric.eta`) of the key or value at byte `offset` of
/// `text`: the last key begun at or before it. When `text` is not valid TOML (a syntax
/// error at `offset`), the path is read from the text before `offset`, completed by one of
/// `expected` (the tokens the parser expected there, e.g. `}`) where that makes it valid,
/// or failing that from the text before the error's line.
pub(crate) fn key_at(text: &str, offset: usize, expected: &[&str]) -> String {
    let offset = offset.min(text.len());
    if let Some(starts) = key_starts(text) {
        return last_key_before(&starts, offset);
    }
    let Some(before) = text.get(..offset) else {
        return String::new();
    };
    if let Some(key) = scalar_line_key(text, offset) {
        return key;
    }
    for ending in std::iter::once(&"").chain(expected) {
        if let Some(starts) = key_starts(&format!("{before}{ending}")) {
            return last_key_before(&starts, offset);
        }
    }
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    key_starts(&text[..line_start])
        .map(|starts| last_key_before(&starts, line_start))
        .unwrap_or_default()
}

/// The key of a `key = value` line holding byte `offset` (a value that does not parse,
/// `fov = 1e400`, or a key given twice), in the table the text before that line leaves
/// open; in a one-line array of scalars, with the element's index (`target[2]`). `None`
/// for other lines (headers, inline tables, nested arrays: [`key_at`] reads those).
fn scalar_line_key(text: &str, offset: usize) -> Option<String> {
    let line_start = text.get(..offset)?.rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[line_start..]
        .find('\n')
        .map_or(text.len(), |i| line_start + i);
    let line = &text[line_start..line_end];
    let (key, value) = line.split_once('=')?;
    let key = key.trim();
    let value = value.trim_start();
    let bare = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
    if key.is_empty() || !key.chars().all(bare) || value.starts_with('{') {
        return None;
    }
    let mut index = String::new();
    if let Some(inner) = value.strip_prefix('[') {
        if inner.contains(['[', '{']) {
            return None;
        }
        let value_start = line_end - value.len();
        let before = text.get(value_start + 1..offset.max(value_start + 1))?;
        index = format!("[{}]", before.matches(',').count());
    }
    const PROBE: &str = "sgcloth_key_probe";
    let starts = key_starts(&format!("{}{PROBE} = 0\n", &text[..line_start]))?;
    let probe = last_key_before(&starts, usize::MAX);
    Some(format!("{}{key}{index}", probe.strip_suffix(PROBE)?))
}

/// Where the table or inline table `path` (`object[1]`) starts in `text`.
pub(crate) fn start_of(text: &str, path: &str) -> Option<Range<usize>> {
    key_starts(text)?
        .into_iter()
        .find(|(_, p)| p == path)
        .map(|(start, _)| start..start)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_paths() {
        let t = "a = 1\n[t]\n\"q k\" = { x = [1, { y = 2 }] }\n[[o]]\n[[o]]\nz.w = 3\n";
        assert_eq!(key_at(t, t.find("a =").unwrap(), &[]), "a");
        assert_eq!(key_at(t, t.find("2 }").unwrap(), &[]), "t.q k.x[1].y");
        assert_eq!(key_at(t, t.find("[1,").unwrap(), &[]), "t.q k.x");
        assert_eq!(key_at(t, t.find("3\n").unwrap(), &[]), "o[1].z.w");
    }
}
