//! The report's execution table: per environment × series, how its test tasks were executed
//! (reset or closed loop) and what that cost — skills, replans, mismatches the closed-loop
//! monitor found, perception questions per solved task, and questions asked again.

use std::fmt::Write as _;

use super::rank;
use super::tables::series_order;
use crate::results::RunRow;
use vispred_sim::ENV_NAMES as ENVS;

/// The Markdown section, or nothing when no run recorded how it executed.
pub fn markdown(runs: &[RunRow]) -> String {
    let recorded: Vec<&RunRow> = runs.iter().filter(|r| r.exec.mode.is_some()).collect();
    if recorded.is_empty() {
        return String::new();
    }
    let mut keys: Vec<(&str, &str)> = recorded.iter().map(|r| (r.env.as_str(), r.approach.as_str())).collect();
    keys.sort_by(|a, b| (rank(&ENVS, a.0), a.0).cmp(&(rank(&ENVS, b.0), b.0)).then(series_order(a.1, b.1)));
    keys.dedup();
    let mut out = String::from(
        "\n## Execution\n\nPer test task, means over the seeds of each run's means: skills executed, replans and \
         mismatches (closed loop: steps after which what the robot perceived did not fit its plan), questions \
         asked again from other views; and the perception questions of all test tasks per solved one.\n\n\
         | environment | approach | mode | seeds | skills | replans | mismatches | questions / solved | re-asked |\n\
         |---|---|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for (env, approach) in keys {
        let rs: Vec<&&RunRow> = recorded.iter().filter(|r| r.env == env && r.approach == approach).collect();
        let mut modes: Vec<&str> = rs.iter().filter_map(|r| r.exec.mode.as_deref()).collect();
        modes.sort_unstable();
        modes.dedup();
        let mean = |f: fn(&RunRow) -> Option<f64>| {
            let v: Vec<f64> = rs.iter().filter_map(|r| f(r)).collect();
            if v.is_empty() { "—".to_string() } else { format!("{:.1}", v.iter().sum::<f64>() / v.len() as f64) }
        };
        let _ = writeln!(
            out,
            "| {env} | {approach} | {} | {} | {} | {} | {} | {} | {} |",
            modes.join(", "),
            rs.len(),
            mean(|r| r.exec.mean_skills),
            mean(|r| r.exec.mean_replans),
            mean(|r| r.exec.mean_mismatches),
            mean(|r| r.exec.questions_per_solved),
            mean(|r| r.exec.mean_reasks),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::ExecRow;

    fn run(env: &str, approach: &str, mode: Option<&str>, replans: f64) -> RunRow {
        RunRow {
            env: env.into(),
            approach: approach.into(),
            exec: ExecRow {
                mode: mode.map(str::to_string),
                mean_skills: Some(4.0),
                mean_replans: Some(replans),
                questions_per_solved: Some(10.0),
                ..ExecRow::default()
            },
            ..RunRow::default()
        }
    }

    #[test]
    fn rows_average_the_seeds_and_say_the_mode() {
        let runs = [
            run("blocks", "oracle [exec.mode=closed-loop]", Some("closed-loop"), 1.0),
            run("blocks", "oracle [exec.mode=closed-loop]", Some("closed-loop"), 2.0),
            run("cover", "oracle", Some("reset"), 0.0),
        ];
        let md = markdown(&runs);
        assert!(md.contains("| cover | oracle | reset | 1 | 4.0 | 0.0 | — | 10.0 | — |"), "{md}");
        assert!(md.contains("| blocks | oracle [exec.mode=closed-loop] | closed-loop | 2 | 4.0 | 1.5 |"), "{md}");
        assert!(md.find("| cover").unwrap() < md.find("| blocks").unwrap(), "the paper's order: {md}");
    }

    #[test]
    fn runs_that_did_not_record_it_give_no_section() {
        assert_eq!(markdown(&[run("cover", "ours", None, 0.0)]), "");
    }
}
