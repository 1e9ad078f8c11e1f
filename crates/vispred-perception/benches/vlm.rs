//! VLM client overhead and concurrency against a local server that answers instantly (or after
//! a fixed delay). `cargo bench -p vispred-perception --bench vlm`.

use std::sync::Arc;
use std::time::{Duration, Instant};

use vispred_perception::vlm::{ClientConfig, Message, Part, Request, VlmClient};

fn server(delay: Duration) -> String {
    let server = Arc::new(tiny_http::Server::http("127.0.0.1:0").unwrap());
    let base = format!("http://{}/v1", server.server_addr().to_ip().unwrap());
    for _ in 0..16 {
        let s = server.clone();
        std::thread::spawn(move || {
            for mut rq in s.incoming_requests() {
                let mut body = Vec::new();
                let _ = rq.as_reader().read_to_end(&mut body);
                std::thread::sleep(delay);
                let reply = r#"{"choices":[{"message":{"role":"assistant","content":"1. a: True"}}],"usage":{"prompt_tokens":1,"completion_tokens":1}}"#;
                let _ = rq.respond(tiny_http::Response::from_string(reply));
            }
        });
    }
    base
}

fn client(base: &str, cap: usize) -> VlmClient {
    let config = ClientConfig { base_url: Some(base.to_string()), max_concurrent: cap, ..ClientConfig::default() };
    VlmClient::new("openai:bench".parse().unwrap(), config, Some("sk-bench".into()), None).unwrap()
}

fn request(i: u64, image: Option<Arc<Vec<u8>>>) -> Request {
    let mut parts = vec![Part::Text(format!("1. block{i} is on block4"))];
    if let Some(png) = image {
        parts.push(Part::Png(png));
    }
    Request {
        messages: vec![Message::system("Answer."), Message::user(parts)],
        temperature: 0.0,
        max_tokens: 64,
        seed: Some(i),
    }
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() {
    let base = server(Duration::ZERO);
    let c = client(&base, 4);
    // Warm up the connection pool.
    for i in 0..20 {
        c.complete(&request(i, None)).unwrap();
    }
    let per = |image: Option<Arc<Vec<u8>>>| {
        let runs: Vec<f64> = (0..9)
            .map(|r| {
                let t0 = Instant::now();
                for i in 0..200 {
                    c.complete(&request(1000 * (r + 1) + i, image.clone())).unwrap();
                }
                t0.elapsed().as_secs_f64() / 200.0 * 1e3
            })
            .collect();
        median(runs)
    };
    println!("client round trip, text only, local server answering instantly: {:.3} ms/request", per(None));
    // A typical crop: 400x300 RGB noise-free gradient, PNG-encoded once (encoding is timed apart).
    let img = image::RgbImage::from_fn(400, 300, |x, y| image::Rgb([(x % 256) as u8, (y % 256) as u8, 128]));
    let t0 = Instant::now();
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).unwrap();
    let encode_ms = t0.elapsed().as_secs_f64() * 1e3;
    println!("PNG encoding of a 400x300 crop: {encode_ms:.3} ms ({} bytes)", png.len());
    println!("client round trip with that image (base64 + JSON): {:.3} ms/request", per(Some(Arc::new(png))));

    // Concurrency: a server taking 20 ms per request; 32 requests from 8 threads.
    let slow = server(Duration::from_millis(20));
    for cap in [1usize, 2, 4, 8] {
        let c = Arc::new(client(&slow, cap));
        let t0 = Instant::now();
        let threads: Vec<_> = (0..8)
            .map(|t| {
                let c = c.clone();
                std::thread::spawn(move || {
                    for i in 0..4 {
                        c.complete(&request(10_000 + t * 10 + i, None)).unwrap();
                    }
                })
            })
            .collect();
        threads.into_iter().for_each(|t| t.join().unwrap());
        let secs = t0.elapsed().as_secs_f64();
        println!("concurrency cap {cap}: 32 requests of 20 ms in {:.3} s = {:.1} requests/s", secs, 32.0 / secs);
    }
}
