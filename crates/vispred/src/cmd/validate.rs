//! `vispred validate`: simulate a plan on the lifted model.

use vispred_plan::plan::parse_plan;
use vispred_plan::validate::validate;

use super::{read_pddl, read_text};
use crate::Exit;
use crate::cli::ValidateArgs;

pub fn run(args: &ValidateArgs) -> Result<u8, Exit> {
    let (domain, problem) = read_pddl(&args.domain, &args.problem)?;
    let text = read_text(&args.plan)?;
    let steps = parse_plan(&text, &args.plan.display().to_string(), &domain, &problem)?;
    match validate(&domain, &problem, &steps) {
        Ok(n) => {
            println!("plan valid: {n} steps, cost {n}");
            Ok(0)
        }
        Err(why) => {
            println!("plan invalid: {why}");
            Ok(1)
        }
    }
}
