//! The real binary inside a memory cgroup of 2 GiB, with default settings: twelve concurrent
//! million-pair requests (171 MB bodies each, 2 GB in sum) are all answered 200 after retries,
//! the process stays alive and the kernel kills nothing. Without the memory budget the same load
//! OOM-killed the service (issue 13).
//!
//! Linux only. The test makes a child of this process's own memory cgroup (cgroup v1:
//! `memory.limit_in_bytes`; v2: `memory.max`), which needs write access to the cgroup tree (root
//! in CI). Where that is not possible it prints why and passes without running.

use bytes::Bytes;
use http_body_util::{BodyExt, Full};
use hyper_util::client::legacy::Client;
use hyper_util::rt::TokioExecutor;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

const LIMIT: u64 = 2 << 30;
const PAIRS: usize = 1_000_000;
const CONCURRENT: usize = 12;

/// A memory cgroup made for the test; removed when dropped.
struct Cgroup {
    dir: PathBuf,
    v2: bool,
}

impl Cgroup {
    /// A child of this process's memory cgroup with a limit of `limit` bytes.
    fn create(limit: u64) -> Result<Self, String> {
        let text = std::fs::read_to_string("/proc/self/cgroup").map_err(|e| e.to_string())?;
        let name = format!("rotsvc-test-{}", std::process::id());
        for line in text.lines() {
            let mut f = line.splitn(3, ':');
            let (_, controllers, path) = (f.next(), f.next().unwrap_or(""), f.next().unwrap_or(""));
            let (root, v2) = if controllers.split(',').any(|c| c == "memory") {
                ("/sys/fs/cgroup/memory", false)
            } else if controllers.is_empty()
                && Path::new("/sys/fs/cgroup/cgroup.controllers").exists()
            {
                ("/sys/fs/cgroup", true)
            } else {
                continue;
            };
            let dir = Path::new(root)
                .join(path.trim_start_matches('/'))
                .join(&name);
            std::fs::create_dir(&dir).map_err(|e| format!("mkdir {}: {e}", dir.display()))?;
            let cg = Cgroup { dir, v2 };
            let file = if v2 {
                "memory.max"
            } else {
                "memory.limit_in_bytes"
            };
            std::fs::write(cg.dir.join(file), limit.to_string())
                .map_err(|e| format!("cannot set {file}: {e}"))?;
            if !v2 {
                // No swap to escape to: the limit is the memory the process can have.
                let _ = std::fs::write(
                    cg.dir.join("memory.memsw.limit_in_bytes"),
                    limit.to_string(),
                );
            }
            return Ok(cg);
        }
        Err("no memory cgroup controller in /proc/self/cgroup".into())
    }

    /// OOM kills in the cgroup so far.
    fn oom_kills(&self) -> u64 {
        let (file, key) = if self.v2 {
            ("memory.events", "oom_kill")
        } else {
            ("memory.oom_control", "oom_kill")
        };
        std::fs::read_to_string(self.dir.join(file))
            .ok()
            .and_then(|t| {
                t.lines()
                    .find_map(|l| l.strip_prefix(key)?.trim().parse().ok())
            })
            .unwrap_or(0)
    }

    /// The peak memory use of the cgroup, where the kernel keeps it.
    fn peak(&self) -> Option<u64> {
        let file = if self.v2 {
            "memory.peak"
        } else {
            "memory.max_usage_in_bytes"
        };
        std::fs::read_to_string(self.dir.join(file))
            .ok()?
            .trim()
            .parse()
            .ok()
    }
}

impl Drop for Cgroup {
    fn drop(&mut self) {
        for _ in 0..50 {
            if std::fs::remove_dir(&self.dir).is_ok() {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A million-pair geodesic request, about 171 MB of JSON.
fn million_pair_body() -> Vec<u8> {
    let mut body = String::with_capacity(180 << 20);
    body.push_str(r#"{"a":{"quaternions":["#);
    for side in 0..2 {
        if side == 1 {
            body.push_str(r#"]},"b":{"quaternions":["#);
        }
        for i in 0..PAIRS {
            if i > 0 {
                body.push(',');
            }
            let x = (i % 100_003) as f64 * 1e-5 + side as f64 * 0.1;
            body.push_str(&format!(
                "[0.7071067811865476,{x:.17},0.49999999999999994,-0.3535533905932738]"
            ));
        }
    }
    body.push_str("]}}");
    body.into_bytes()
}

#[test]
fn twelve_million_pair_requests_in_a_2_gib_cgroup_all_complete_and_nothing_is_killed() {
    if !cfg!(target_os = "linux") {
        eprintln!("skipped: cgroups are Linux's");
        return;
    }
    let cgroup = match Cgroup::create(LIMIT) {
        Ok(c) => c,
        Err(why) => {
            eprintln!("skipped: cannot make a memory cgroup here ({why})");
            return;
        }
    };
    let port = free_port();
    // The service must be in the cgroup before it starts: it sizes its memory budget from the
    // cgroup's limit at start. A shell enters it, then becomes the service.
    let procs = cgroup.dir.join("cgroup.procs");
    let child = Command::new("sh")
        .arg("-c")
        .arg(r#"echo $$ > "$1" && exec "$2""#)
        .arg("sh")
        .arg(&procs)
        .arg(env!("CARGO_BIN_EXE_rotation-service"))
        .env("ROTSVC_BIND", format!("127.0.0.1:{port}"))
        .env("ROTSVC_LOG", "error")
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut server = Server(child);
    let body = Bytes::from(million_pair_body());
    assert!(body.len() > 160_000_000, "{}", body.len());
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let (statuses, elapsed) = runtime.block_on(async move {
        let client: Client<_, Full<Bytes>> = Client::builder(TokioExecutor::new())
            .pool_max_idle_per_host(0)
            .build_http();
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(30) {
            let uri = format!("http://127.0.0.1:{port}/healthz")
                .parse::<hyper::Uri>()
                .unwrap();
            if client.get(uri).await.is_ok() {
                break;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        let client = Arc::new(client);
        let start = Instant::now();
        let tasks: Vec<_> = (0..CONCURRENT)
            .map(|_| {
                let (client, body) = (client.clone(), body.clone());
                tokio::spawn(async move {
                    let mut statuses = Vec::new();
                    loop {
                        let req =
                            hyper::Request::post(format!("http://127.0.0.1:{port}/v1/distances"))
                                .header("content-type", "application/json")
                                .body(Full::new(body.clone()))
                                .unwrap();
                        let resp = client.request(req).await.expect("no reset connection");
                        let status = resp.status().as_u16();
                        let retry = resp.headers().contains_key("retry-after");
                        let answer = resp
                            .into_body()
                            .collect()
                            .await
                            .expect("a whole answer")
                            .to_bytes();
                        statuses.push(status);
                        match status {
                            200 => {
                                let v: serde_json::Value = serde_json::from_slice(&answer).unwrap();
                                assert_eq!(v["count"], PAIRS);
                                return statuses;
                            }
                            503 => {
                                assert!(retry, "503 carries Retry-After");
                                tokio::time::sleep(Duration::from_millis(250)).await;
                            }
                            other => panic!("{other}: {}", String::from_utf8_lossy(&answer)),
                        }
                        assert!(statuses.len() < 2000, "no progress: {statuses:?}");
                    }
                })
            })
            .collect();
        let mut all = Vec::new();
        for t in tasks {
            all.push(t.await.expect("a request task"));
        }
        (all, start.elapsed())
    });
    let alive = server.0.try_wait().unwrap().is_none();
    let kills = cgroup.oom_kills();
    let waited: usize = statuses.iter().map(|s| s.len() - 1).sum();
    eprintln!(
        "12 × 1e6 pairs in a 2 GiB cgroup: {:.1} s, {waited} answers 503 before the 200s, peak {:?} bytes, oom kills {kills}",
        elapsed.as_secs_f64(),
        cgroup.peak()
    );
    assert!(alive, "the service is alive");
    assert_eq!(kills, 0, "no OOM kill in the cgroup");
    assert!(statuses.iter().all(|s| s.last() == Some(&200)));
    if let Some(peak) = cgroup.peak() {
        assert!(peak < LIMIT, "peak {peak} within the limit");
    }
    drop(server);
}
