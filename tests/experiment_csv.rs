//! `trials.csv` keeps the column contract of issue 7 (with the collision response added last), quotes
//! what needs quoting, and reads back, also a file written before the last column was added;
//! `trials.jsonl` round-trips every field.

use parsurg::experiment::trials::{
    read_csv, read_jsonl, write_csv, write_jsonl, CsvRow, CSV_COLUMNS,
};
use parsurg::experiment::{CollisionResponse, Task, TrialRecord, TrialResult};

fn record(trial: u32, success: bool, failure: Option<&str>) -> TrialRecord {
    TrialRecord {
        trial,
        result: TrialResult {
            task: Task::Debridement,
            plan: "hcsm".into(),
            seed: 12_345_678_901_234_567_890,
            success,
            completion_time_s: 11.37,
            collisions: 2,
            pieces_in_bowl: 5,
            pieces_total: 6,
            throws_completed: 0,
            throws_total: 0,
            max_concurrent_moving_arms: 2,
            failure: failure.map(str::to_owned),
            wall_time_s: Some(0.25),
            sim_time_s: 12.0,
            predicted_completion_time_s: None,
            lower_bound_s: None,
            schedule: None,
        },
        collision_response: CollisionResponse::None,
    }
}

#[test]
fn header_is_the_issue_contract() {
    assert_eq!(
        CSV_COLUMNS.join(","),
        "task,plan,trial,seed,success,completion_time_s,collisions,pieces_done,throws_done,failure_reason,wall_time_s,collision_response"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trials.csv");
    write_csv(&path, &[]).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(text, format!("{}\n", CSV_COLUMNS.join(",")));
}

#[test]
fn rows_are_written_and_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trials.csv");
    let mut stopped = record(
        1,
        false,
        Some("timeout after 120 s, piece \"3\" not grasped"),
    );
    stopped.collision_response = CollisionResponse::Stop { pause_secs: 1.0 };
    let records = [record(0, true, None), stopped];
    write_csv(&path, &records).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3);
    assert_eq!(
        lines[1],
        "debridement,hcsm,0,12345678901234567890,true,11.37,2,5,0,,0.25,none"
    );
    assert_eq!(
        lines[2],
        "debridement,hcsm,1,12345678901234567890,false,11.37,2,5,0,\"timeout after 120 s, piece \"\"3\"\" not grasped\",0.25,stop:1"
    );
    let rows = read_csv(&path).unwrap();
    assert_eq!(rows, records.iter().map(CsvRow::from).collect::<Vec<_>>());
    assert_eq!(
        rows[1].failure_reason,
        "timeout after 120 s, piece \"3\" not grasped"
    );
}

#[test]
fn a_csv_without_the_collision_response_column_reads_as_none() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trials.csv");
    std::fs::write(
        &path,
        format!(
            "{}\ndebridement,hcsm,0,7,true,11.37,2,5,0,,0.25\n",
            CSV_COLUMNS[..11].join(",")
        ),
    )
    .unwrap();
    let rows = read_csv(&path).unwrap();
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].collision_response, CollisionResponse::None);
    assert_eq!(rows[0].seed, 7);
}

#[test]
fn a_csv_with_another_header_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trials.csv");
    std::fs::write(&path, "task,plan\ndebridement,hcsm\n").unwrap();
    let err = read_csv(&path).unwrap_err().to_string();
    assert!(
        err.contains("trials.csv") && err.contains("header"),
        "{err}"
    );
}

#[test]
fn jsonl_round_trips_and_names_a_bad_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trials.jsonl");
    let records = vec![record(0, true, None), record(1, false, Some("IK failed"))];
    write_jsonl(&path, &records).unwrap();
    assert_eq!(read_jsonl(&path).unwrap(), records);
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.push_str("{\"trial\": 2}\n");
    std::fs::write(&path, text).unwrap();
    let err = read_jsonl(&path).unwrap_err().to_string();
    assert!(err.contains("line 3"), "{err}");
}
