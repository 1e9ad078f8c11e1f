//! `vispred vlm check`: one small request to test a key or a local server.

use std::sync::Arc;

use vispred_core::text::{escape_control, for_message};
use vispred_perception::vlm::{ClientConfig, Message, Part, Request, VlmClient};

use crate::cli::{VlmArgs, VlmCommand};
use crate::exit::Exit;

pub fn run(cmd: &VlmCommand) -> Result<u8, Exit> {
    match cmd {
        VlmCommand::Check(args) => check(args),
    }
}

/// The client for `args` (no cache), with the base URL from the flag or $VISPRED_VLM_BASE_URL.
pub fn client(args: &VlmArgs, cache: Option<Arc<dyn vispred_perception::vlm::ReplyCache>>) -> Result<VlmClient, Exit> {
    let base_url =
        args.vlm_base_url.clone().or_else(|| std::env::var("VISPRED_VLM_BASE_URL").ok()).filter(|u| !u.is_empty());
    let config = ClientConfig { base_url, ..ClientConfig::default() };
    VlmClient::new(args.vlm.clone(), config, None, cache).map_err(Exit::error)
}

/// A 48x48 PNG: a red square on white.
fn test_image() -> Vec<u8> {
    let img = image::RgbImage::from_fn(48, 48, |x, y| {
        if (12..36).contains(&x) && (12..36).contains(&y) {
            image::Rgb([220, 20, 20])
        } else {
            image::Rgb([255, 255, 255])
        }
    });
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png).expect("encoding a small PNG in memory");
    out
}

fn check(args: &VlmArgs) -> Result<u8, Exit> {
    let client = client(args, None)?;
    let request = Request {
        messages: vec![
            Message::system("You are a helpful assistant. Answer in one short line."),
            Message::user(vec![
                Part::Text("What colour is the square in the middle of this image? Answer with one word.".into()),
                Part::Png(Arc::new(test_image())),
            ]),
        ],
        temperature: 0.0,
        max_tokens: 16,
        seed: Some(0),
    };
    // The client hands back replies and errors clean already; what is printed is escaped
    // again (and the reply cut to a line) so that nothing from the server reaches the
    // terminal raw even if that ever changes.
    match client.complete(&request) {
        Ok(reply) => {
            println!("model:    {}", escape_control(&client.spec().to_string()));
            println!("reply:    {}", for_message(reply.text.trim(), 500));
            println!("latency:  {:.3} s ({} attempt(s))", reply.latency.as_secs_f64(), reply.attempts);
            println!("tokens:   {} in, {} out", reply.usage.input_tokens, reply.usage.output_tokens);
            Ok(0)
        }
        Err(e) => {
            eprintln!("error: {}", escape_control(&e.to_string()));
            Ok(1)
        }
    }
}
