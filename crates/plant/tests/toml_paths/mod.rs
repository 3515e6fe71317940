//! Paths into a TOML document as the load errors write them (`arms[1].fore.mass`,
//! `plant.objects[0].cups[1].position[0]`): for the tests that set every numeric field of a
//! shipped file to a bad value and check the error names that field.

/// Every numeric leaf under `v`, with its path as written.
pub fn numeric_leaves(v: &toml::Value, path: String, out: &mut Vec<String>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                numeric_leaves(v, p, out);
            }
        }
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                numeric_leaves(v, format!("{path}[{i}]"), out);
            }
        }
        toml::Value::Integer(_) | toml::Value::Float(_) => out.push(path),
        _ => {}
    }
}

/// Sets the leaf at `path` (as [`numeric_leaves`] writes it) to `to`.
pub fn set_leaf(v: &mut toml::Value, path: &str, to: toml::Value) {
    let mut cur = v;
    for part in path.split('.') {
        let (key, indices) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        cur = &mut cur[key];
        for idx in indices.split(['[', ']']).filter(|s| !s.is_empty()) {
            cur = &mut cur[idx.parse::<usize>().unwrap()];
        }
    }
    *cur = to;
}
