//! `parsurg log export LOG --out DIR`: one CSV file per channel, flat columns for pandas and R.
//!
//! Columns: `utime` (the event's timestamp, µs), then every field of the message by its LCM name
//! (in name order, as `log dump` prints them);
//! arrays spread as `name_0`, `name_1`, …; nested structs flattened with dots (`left.width`,
//! `pose_0.position_m_2`). A message field called `utime` (most parsurg types have one) becomes
//! `msg_utime`. Stereo frames' pixels are summarised as `left.data.bytes` and `left.data.crc32`.
//! Rows of a variable-length array with fewer elements leave the extra columns empty. `channels.csv`
//! lists each channel with its type, file and row count.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use serde_json::Value;

use super::log_dump::{decode, Channels, Events};

/// The rows of one channel, columns in order of first appearance.
#[derive(Default)]
struct Table {
    type_name: &'static str,
    columns: Vec<String>,
    index: HashMap<String, usize>,
    rows: Vec<Vec<(usize, String)>>,
}

impl Table {
    fn column(&mut self, name: String) -> usize {
        if let Some(&i) = self.index.get(&name) {
            return i;
        }
        self.columns.push(name.clone());
        self.index.insert(name, self.columns.len() - 1);
        self.columns.len() - 1
    }

    fn push(&mut self, utime: i64, fields: &Value) {
        let mut flat = Vec::new();
        if let Value::Object(map) = fields {
            for (k, v) in map {
                let name = if k == "utime" {
                    "msg_utime"
                } else {
                    k.as_str()
                };
                flatten(name, v, &mut flat);
            }
        } else {
            flatten("value", fields, &mut flat);
        }
        let mut row = vec![(self.column("utime".to_owned()), utime.to_string())];
        for (name, cell) in flat {
            row.push((self.column(name), cell));
        }
        self.rows.push(row);
    }

    fn write(&self, path: &Path) -> anyhow::Result<()> {
        let mut w = csv::Writer::from_path(path)
            .with_context(|| format!("cannot create `{}`", path.display()))?;
        let fail = |e: csv::Error| anyhow::anyhow!("cannot write `{}`: {e}", path.display());
        w.write_record(&self.columns).map_err(fail)?;
        let mut record = vec![String::new(); self.columns.len()];
        for row in &self.rows {
            record.iter_mut().for_each(String::clear);
            for (i, cell) in row {
                record[*i].clone_from(cell);
            }
            w.write_record(&record).map_err(fail)?;
        }
        w.flush()
            .with_context(|| format!("cannot write `{}`", path.display()))
    }
}

/// Leaf cells of `value` under `name`: objects joined with dots, arrays with `_i`.
fn flatten(name: &str, value: &Value, out: &mut Vec<(String, String)>) {
    match value {
        Value::Object(map) => {
            for (k, v) in map {
                flatten(&format!("{name}.{k}"), v, out);
            }
        }
        Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                flatten(&format!("{name}_{i}"), v, out);
            }
        }
        Value::Null => out.push((name.to_owned(), String::new())),
        Value::String(s) => out.push((name.to_owned(), s.clone())),
        other => out.push((name.to_owned(), other.to_string())),
    }
}

/// A file name for `channel`: its characters outside `[A-Za-z0-9._-]` as `_`, made unique.
fn file_name(channel: &str, taken: &mut BTreeMap<String, ()>) -> String {
    let base: String = channel
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    let mut name = format!("{base}.csv");
    let mut n = 2;
    while taken.contains_key(&name) || name == "channels.csv" {
        name = format!("{base}-{n}.csv");
        n += 1;
    }
    taken.insert(name.clone(), ());
    name
}

pub fn export(file: &Path, out: &Path, channels: Option<&str>) -> anyhow::Result<ExitCode> {
    let channels = Channels::new(channels)?;
    if out.exists() && !out.is_dir() {
        anyhow::bail!("--out `{}` is not a folder", out.display());
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create --out folder `{}`", out.display()))?;
    let mut events = Events::open(file)?;
    let mut tables: BTreeMap<String, Table> = BTreeMap::new();
    let (mut total, mut undecoded) = (0_u64, 0_u64);
    for event in events.by_ref() {
        if !channels.wants(&event.channel) {
            continue;
        }
        total += 1;
        let decoded = decode(&event, false);
        let (Some(type_name), Ok(fields)) = (decoded.type_name, decoded.fields) else {
            undecoded += 1;
            continue;
        };
        let table = tables.entry(event.channel.clone()).or_default();
        if table.type_name.is_empty() {
            table.type_name = type_name;
        } else if table.type_name != type_name {
            // One CSV holds one type: a channel carrying two is split by type.
            let key = format!("{} ({type_name})", event.channel);
            let other = tables.entry(key).or_default();
            other.type_name = type_name;
            other.push(event.utime, &fields);
            continue;
        }
        table.push(event.utime, &fields);
    }
    let mut taken = BTreeMap::new();
    let index_path = out.join("channels.csv");
    let mut index = csv::Writer::from_path(&index_path)
        .with_context(|| format!("cannot create `{}`", index_path.display()))?;
    let index_fail =
        |e: csv::Error| anyhow::anyhow!("cannot write `{}`: {e}", index_path.display());
    index
        .write_record(["channel", "type", "file", "rows"])
        .map_err(index_fail)?;
    for (channel, table) in &tables {
        let name = file_name(channel, &mut taken);
        let path: PathBuf = out.join(&name);
        table.write(&path)?;
        index
            .write_record([
                channel.as_str(),
                table.type_name,
                &name,
                &table.rows.len().to_string(),
            ])
            .map_err(index_fail)?;
    }
    index
        .flush()
        .with_context(|| format!("cannot write `{}`", index_path.display()))?;
    eprintln!(
        "parsurg log export: {} events of {} channels into {}",
        total - undecoded,
        tables.len(),
        out.display()
    );
    if let Some(e) = events.fatal.take() {
        eprintln!("parsurg log export: error: {e}");
    }
    if undecoded > 0 {
        eprintln!(
            "parsurg log export: {undecoded} of {total} events in {} not decoded (left out)",
            file.display()
        );
    }
    Ok(if events.reports > 0 || undecoded > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_structs_and_arrays_flatten_to_dotted_and_numbered_columns() {
        let mut t = Table::default();
        let fields = serde_json::json!({
            "utime": 5,
            "name": ["a", "b"],
            "pose": [{"position_m": [1.0, 2.0, 3.0]}],
            "ok": true,
            "missing": null,
        });
        t.push(7, &fields);
        assert_eq!(
            t.columns,
            [
                "utime",
                "missing",
                "name_0",
                "name_1",
                "ok",
                "pose_0.position_m_0",
                "pose_0.position_m_1",
                "pose_0.position_m_2",
                "msg_utime",
            ]
        );
        let cells: Vec<&str> = t.rows[0].iter().map(|(_, c)| c.as_str()).collect();
        assert_eq!(cells, ["7", "", "a", "b", "true", "1.0", "2.0", "3.0", "5"]);
    }

    #[test]
    fn channel_names_become_unique_file_names() {
        let mut taken = BTreeMap::new();
        assert_eq!(
            file_name("PSM1/measured_js", &mut taken),
            "PSM1_measured_js.csv"
        );
        assert_eq!(
            file_name("PSM1_measured_js", &mut taken),
            "PSM1_measured_js-2.csv"
        );
        assert_eq!(file_name("channels", &mut taken), "channels-2.csv");
    }
}
