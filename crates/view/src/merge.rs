//! Saving over a file as it was written: the edited description's TOML laid
//! over the original text with `toml_edit`, so that what did not change
//! keeps its place, its formatting and its comments.
//!
//! Values are compared by meaning (`4` and `4.0` are the same number, `0.7`
//! and `[0.7, 0.7, 0.7]` the same colour): an
//! unchanged value keeps its text; a changed one is replaced in place,
//! keeping the comment after it; keys the description no longer has are
//! dropped, new ones appended to their table (empty arrays, which mean what
//! an absent key means, are not added). `[[lights]]` and the other
//! arrays of tables are paired by position (a light deleted from the middle
//! moves the comments of the ones after it up by one).

use toml_edit::{ArrayOfTables, DocumentMut, Item, TableLike, Value};

/// `new` (the description as the serializer writes it) laid over `old`
/// (the file as it was); `None` where `old` is not TOML that `toml_edit`
/// reads (the caller then writes `new` as it is).
pub(crate) fn over(old: &str, new: &str) -> Option<String> {
    let mut doc: DocumentMut = old.parse().ok()?;
    let new: DocumentMut = new.parse().ok()?;
    merge_table(doc.as_table_mut(), new.as_table());
    Some(doc.to_string())
}

/// Whether two numbers, strings, ... mean the same (integers and floats by
/// value).
fn same_value(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::String(x), Value::String(y)) => x.value() == y.value(),
        (Value::Boolean(x), Value::Boolean(y)) => x.value() == y.value(),
        (Value::Datetime(x), Value::Datetime(y)) => x.value() == y.value(),
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y.iter()).all(|(p, q)| same_value(p, q))
        }
        (Value::InlineTable(x), Value::InlineTable(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| same_value(v, w)))
        }
        // The format's colours and scales: a number is the array of three
        // of it (only where both are valid does a file hold one and the
        // description the other).
        (Value::Array(x), y) | (y, Value::Array(x)) if x.len() == 3 && number(y).is_some() => {
            x.iter().all(|p| same_value(p, y))
        }
        _ => match (number(a), number(b)) {
            (Some(x), Some(y)) => x == y,
            _ => false,
        },
    }
}

/// An empty array: what a file that leaves the key out means.
fn empty(item: &Item) -> bool {
    match item {
        Item::Value(Value::Array(a)) => a.is_empty(),
        Item::ArrayOfTables(a) => a.is_empty(),
        _ => false,
    }
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Integer(i) => Some(*i.value() as f64),
        Value::Float(f) => Some(*f.value()),
        _ => None,
    }
}

/// `item` as one value (a table as an inline table, an array of tables as
/// an array of them), for comparing items written in different styles.
fn as_value(item: &Item) -> Option<Value> {
    item.clone().into_value().ok()
}

fn same_item(a: &Item, b: &Item) -> bool {
    match (as_value(a), as_value(b)) {
        (Some(x), Some(y)) => same_value(&x, &y),
        _ => false,
    }
}

/// Lays table `new` over `old` (a table or an inline table) key by key.
fn merge_table(old: &mut dyn TableLike, new: &dyn TableLike) {
    let gone: Vec<String> = old
        .iter()
        .map(|(k, _)| k.to_string())
        .filter(|k| !new.contains_key(k))
        .collect();
    for k in gone {
        old.remove(&k);
    }
    for (k, item) in new.iter() {
        match old.get_mut(k) {
            Some(o) => merge_item(o, item),
            None if empty(item) => {}
            None => {
                old.insert(k, item.clone());
            }
        }
    }
}

fn merge_tables(old: &mut ArrayOfTables, new: &ArrayOfTables) {
    while old.len() > new.len() {
        old.remove(old.len() - 1);
    }
    for (i, t) in new.iter().enumerate() {
        match old.get_mut(i) {
            Some(o) => merge_table(o, t),
            None => old.push(t.clone()),
        }
    }
}

fn merge_value(old: &mut Value, new: &Value) {
    if same_value(old, new) {
        return;
    }
    if let (Value::InlineTable(a), Value::InlineTable(b)) = (&mut *old, new) {
        merge_table(a, b);
        return;
    }
    // Replaced, with the old one's surroundings (the comment after it).
    let decor = old.decor().clone();
    *old = new.clone();
    *old.decor_mut() = decor;
}

fn merge_item(old: &mut Item, new: &Item) {
    if same_item(old, new) {
        return;
    }
    match (&mut *old, new) {
        (Item::Table(a), Item::Table(b)) => merge_table(a, b),
        (Item::ArrayOfTables(a), Item::ArrayOfTables(b)) => merge_tables(a, b),
        (Item::Value(a), Item::Value(b)) => merge_value(a, b),
        // A table the file wrote inline stays inline.
        (Item::Value(a @ Value::InlineTable(_)), Item::Table(b)) => {
            merge_value(a, &Value::InlineTable(b.clone().into_inline_table()))
        }
        _ => *old = new.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OLD: &str = r#"# A scene with notes.
name = "notes"   # the title

[camera]
position = [0, 4, 8]   # where we stand
hfov = 60

# The key light.
[[lights]]
position = [2, 5, 2]
intensity = 40   # watts per steradian

# The fill light.
[[lights]]
position = [-3, 4, 1]
intensity = 30
"#;

    #[test]
    fn unchanged_text_and_comments_stay_and_edits_land_in_place() {
        let new = r#"name = "notes"

[camera]
position = [0.0, 4.0, 8.0]
hfov = 45.0

[[lights]]
position = [2.0, 5.0, 2.0]
intensity = 80.0

[[lights]]
position = [-3.0, 4.0, 1.0]
intensity = 30.0
color = [1.0, 0.5, 0.5]
"#;
        let out = over(OLD, new).unwrap();
        for kept in [
            "# A scene with notes.",
            "name = \"notes\"   # the title",
            "position = [0, 4, 8]   # where we stand",
            "# The key light.",
            "# The fill light.",
            "position = [-3, 4, 1]",
        ] {
            assert!(out.contains(kept), "{kept:?} lost:\n{out}");
        }
        assert!(out.contains("hfov = 45.0"), "{out}");
        assert!(
            out.contains("intensity = 80.0   # watts per steradian"),
            "{out}"
        );
        assert!(out.contains("color = [1.0, 0.5, 0.5]"), "{out}");
        // The same values as the new text.
        let a: toml::Table = toml::from_str(&out).unwrap();
        let b: toml::Table = toml::from_str(new).unwrap();
        assert_eq!(a.len(), b.len());
        assert_eq!(a["lights"].as_array().unwrap().len(), 2);
        assert_eq!(a["lights"][0]["intensity"].as_float(), Some(80.0));
    }

    #[test]
    fn removed_keys_and_tables_go_and_new_ones_come() {
        let new = r#"name = "notes"

[camera]
position = [0.0, 4.0, 8.0]

[[lights]]
position = [2.0, 5.0, 2.0]
intensity = 40.0

[animation]
fps = 24.0
"#;
        let out = over(OLD, new).unwrap();
        assert!(!out.contains("hfov"), "{out}");
        assert!(!out.contains("[-3, 4, 1]"), "{out}");
        assert!(out.contains("# The key light."), "{out}");
        assert!(
            out.contains("[animation]") && out.contains("fps = 24.0"),
            "{out}"
        );
        let a: toml::Table = toml::from_str(&out).unwrap();
        assert_eq!(a["lights"].as_array().unwrap().len(), 1);
    }

    #[test]
    fn an_inline_table_stays_inline() {
        let old = "light_mesh = { step = 0.5, k = 2 }  # fine mesh\n";
        let new = "[light_mesh]\nstep = 0.25\nk = 2.0\n";
        let out = over(old, new).unwrap();
        assert_eq!(out, "light_mesh = { step = 0.25, k = 2 }  # fine mesh\n");
    }

    #[test]
    fn a_grey_stays_a_number_and_empty_arrays_are_not_added() {
        let old = "albedo = 0.7  # chalk\n";
        let new = "imports = []\nalbedo = [0.7, 0.7, 0.7]\n";
        assert_eq!(over(old, new).unwrap(), old);
        let out = over(old, "albedo = [0.7, 0.5, 0.5]\n").unwrap();
        assert_eq!(out, "albedo = [0.7, 0.5, 0.5]  # chalk\n");
    }

    #[test]
    fn text_that_is_not_toml_is_refused() {
        assert_eq!(over("x = [", "x = 1\n"), None);
    }
}
