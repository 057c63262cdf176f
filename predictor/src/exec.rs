//! External predictors: `exec:<command>` starts the user's program and speaks JSON Lines over its
//! stdin/stdout; `tcp:HOST:PORT` speaks the same messages, each prefixed by its length, to a
//! long-lived server. The protocol is specified in `docs/protocol.md`.
//!
//! Robust by design: every call has a timeout; a crash, a garbage line, a NaN, a matrix that is not a
//! rotation, a wrong or missing instance id each become a failed prediction with the reason; a dead
//! or hung process is restarted up to `max_restarts` times, after which its objects fail without
//! restarting; the program's stderr goes to a log file.

use crate::files::{write_frame_mask_png, write_frame_rgb_png, write_npy_f32};
use crate::{PosePredictor, PredictError, Prediction, validate};
use nalgebra::{Matrix3, Vector3};
use posebench_core::{Observation, Pose, PoseEstimate, check_rotation};
use serde_json::{Value, json};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::Duration;

/// The protocol version this side speaks.
pub const PROTOCOL_VERSION: u32 = 1;

/// Options of an external predictor.
#[derive(Clone, Debug, PartialEq)]
pub struct ExecOptions {
    /// Timeout of one `predict` call (and of `hello`). Default 60 s.
    pub timeout: Duration,
    /// How often a dead or hung process is restarted. Default 3.
    pub max_restarts: u32,
    /// Folder for the frame files and the stderr log.
    pub work_dir: PathBuf,
}

/// How to reach the predictor.
#[derive(Clone, Debug, PartialEq)]
pub enum Endpoint {
    /// A command line, run with `sh -c`.
    Exec(String),
    /// `host:port` of a server; messages are length-prefixed (4-byte big-endian).
    Tcp(String),
}

/// How a call failed.
#[derive(Debug)]
enum CallError {
    /// The process died, hung or the connection broke: restart.
    Transport(String),
    /// The reply was not JSON: fail this call's objects, keep the process.
    Garbage(String),
}

impl std::fmt::Display for CallError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CallError::Transport(m) | CallError::Garbage(m) => f.write_str(m),
        }
    }
}

enum Link {
    Process { child: Child, stdin: ChildStdin, lines: Receiver<Option<String>> },
    Tcp { stream: std::net::TcpStream },
}

/// An external predictor.
pub struct ExecPredictor {
    id: String,
    endpoint: Endpoint,
    options: ExecOptions,
    link: Option<Link>,
    restarts: u32,
    /// Why the last start or call failed (given with the objects once the restarts are used up).
    last_error: String,
    calls: u64,
    /// Human-readable problems (restarts, protocol errors) for the run log.
    pub events: Vec<String>,
    /// Tracking mode: the sequence frame of the request being made.
    frame: Option<posebench_core::SequenceFrame>,
}

/// The extensions this side speaks, by name and version, announced in `hello` (`docs/protocol.md`):
/// `tracking` 1 — a sequence's frames carry `sequence` and arrive in order.
pub const EXTENSIONS: [(&str, u32); 1] = [("tracking", 1)];

/// The conventions announced in `hello`.
pub fn conventions() -> Value {
    json!({
        "camera_frame": "opencv (x right, y down, z forward)",
        "units": "metres",
        "pose": "camera_from_object: x_cam = R x_obj + t",
        "rotation": "row-major 3x3 R",
        "box": "centre of the object's box at t; size = full side lengths along the object's x, y, z",
        "depth": "z-depth in metres (not ray length), 0 = no data, .npy float32 (H, W)",
        "masks": "8-bit PNG, 255 = object"
    })
}

impl ExecPredictor {
    /// A predictor with the id it is listed under (`exec:…` or `tcp:…`).
    pub fn new(id: &str, endpoint: Endpoint, options: ExecOptions) -> Self {
        ExecPredictor {
            id: id.to_owned(),
            endpoint,
            options,
            link: None,
            restarts: 0,
            last_error: String::new(),
            calls: 0,
            events: Vec::new(),
            frame: None,
        }
    }

    /// Parses `exec:<command>` or `tcp:<host>:<port>`.
    pub fn parse_id(id: &str) -> Option<Endpoint> {
        if let Some(cmd) = id.strip_prefix("exec:") {
            return (!cmd.trim().is_empty()).then(|| Endpoint::Exec(cmd.to_owned()));
        }
        id.strip_prefix("tcp:").filter(|a| a.contains(':')).map(|a| Endpoint::Tcp(a.to_owned()))
    }

    /// Why no more calls are made, once the process is down and its restarts are used up.
    fn given_up(&self) -> Option<String> {
        (self.link.is_none() && self.restarts > self.options.max_restarts).then(|| {
            format!("predictor gave up after {} restarts: {}", self.options.max_restarts, self.last_error)
        })
    }

    fn log_path(&self) -> PathBuf {
        self.options.work_dir.join("predictor.stderr.log")
    }

    fn connect(&mut self) -> Result<(), String> {
        std::fs::create_dir_all(&self.options.work_dir)
            .map_err(|e| format!("{}: {e}", self.options.work_dir.display()))?;
        let link = match &self.endpoint {
            Endpoint::Exec(cmd) => {
                let log = std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(self.log_path())
                    .map_err(|e| format!("{}: {e}", self.log_path().display()))?;
                let mut child = Command::new("sh")
                    .arg("-c")
                    .arg(cmd)
                    .stdin(Stdio::piped())
                    .stdout(Stdio::piped())
                    .stderr(Stdio::from(log))
                    .spawn()
                    .map_err(|e| format!("cannot start {cmd:?}: {e}"))?;
                let stdin = child.stdin.take().ok_or("no stdin")?;
                let stdout = child.stdout.take().ok_or("no stdout")?;
                let (tx, rx) = channel();
                std::thread::spawn(move || {
                    let mut reader = BufReader::new(stdout);
                    loop {
                        let mut line = String::new();
                        match reader.read_line(&mut line) {
                            Ok(0) | Err(_) => {
                                let _ = tx.send(None);
                                return;
                            }
                            Ok(_) => {
                                if tx.send(Some(line)).is_err() {
                                    return;
                                }
                            }
                        }
                    }
                });
                Link::Process { child, stdin, lines: rx }
            }
            Endpoint::Tcp(addr) => {
                let stream = std::net::TcpStream::connect(addr)
                    .map_err(|e| format!("cannot connect to {addr}: {e}"))?;
                stream.set_read_timeout(Some(self.options.timeout)).map_err(|e| e.to_string())?;
                Link::Tcp { stream }
            }
        };
        self.link = Some(link);
        let extensions: serde_json::Map<String, Value> =
            EXTENSIONS.iter().map(|(name, v)| ((*name).to_owned(), json!(v))).collect();
        let hello = json!({
            "type": "hello",
            "protocol": PROTOCOL_VERSION,
            "conventions": conventions(),
            "extensions": extensions,
        });
        let reply = self.call(&hello).map_err(|e| e.to_string())?;
        match (reply["type"].as_str(), reply["protocol"].as_u64()) {
            (Some("hello"), Some(v)) if v == u64::from(PROTOCOL_VERSION) => Ok(()),
            _ => Err(format!("bad hello reply: {}", truncate(&reply.to_string()))),
        }
    }

    fn disconnect(&mut self) {
        if let Some(Link::Process { mut child, .. }) = self.link.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    /// Sends one message and waits for one reply (within the timeout).
    fn call(&mut self, msg: &Value) -> Result<Value, CallError> {
        let line = self.exchange(msg).map_err(CallError::Transport)?;
        parse_line(&line).map_err(CallError::Garbage)
    }

    fn exchange(&mut self, msg: &Value) -> Result<String, String> {
        let timeout = self.options.timeout;
        let line = match self.link.as_mut().ok_or("not connected")? {
            Link::Process { stdin, lines, child } => {
                let mut text = msg.to_string();
                text.push('\n');
                stdin
                    .write_all(text.as_bytes())
                    .and_then(|()| stdin.flush())
                    .map_err(|e| format!("write to the predictor failed: {e}"))?;
                match lines.recv_timeout(timeout) {
                    Ok(Some(l)) => l,
                    Ok(None) | Err(RecvTimeoutError::Disconnected) => {
                        let status = child
                            .try_wait()
                            .ok()
                            .flatten()
                            .map_or("still running".to_owned(), |s| s.to_string());
                        return Err(format!("the predictor closed its output ({status})"));
                    }
                    Err(RecvTimeoutError::Timeout) => {
                        return Err(format!("no reply within {:.1} s", timeout.as_secs_f64()));
                    }
                }
            }
            Link::Tcp { stream } => {
                let body = msg.to_string().into_bytes();
                stream
                    .write_all(&(body.len() as u32).to_be_bytes())
                    .and_then(|()| stream.write_all(&body))
                    .map_err(|e| e.to_string())?;
                let mut len = [0u8; 4];
                stream.read_exact(&mut len).map_err(|e| format!("no reply: {e}"))?;
                let n = u32::from_be_bytes(len) as usize;
                if n > 64 << 20 {
                    return Err(format!("reply of {n} bytes is too large"));
                }
                let mut buf = vec![0u8; n];
                stream.read_exact(&mut buf).map_err(|e| format!("short reply: {e}"))?;
                String::from_utf8_lossy(&buf).into_owned()
            }
        };
        Ok(line)
    }

    fn write_frame(&self, obs: &Observation) -> Result<Value, String> {
        let dir = self.options.work_dir.join(format!("frame_{:06}", self.calls));
        let k = &obs.intrinsics;
        let (w, h) = (k.width_px, k.height_px);
        let io = |e: std::io::Error| format!("writing frame files in {}: {e}", dir.display());
        let rgb = dir.join("rgb.png");
        write_frame_rgb_png(&rgb, w, h, &obs.rgb_hxwx3).map_err(io)?;
        let depth = dir.join("depth.npy");
        write_npy_f32(&depth, h as usize, w as usize, &obs.depth_hxw_m).map_err(io)?;
        let mut objects = Vec::new();
        for q in &obs.objects {
            let mask = dir.join(format!("mask_{}.png", q.instance_id));
            write_frame_mask_png(&mask, w, h, &q.mask_hxw).map_err(io)?;
            objects.push(json!({ "instance_id": q.instance_id, "category": q.category, "bbox_xywh": q.bbox_xywh, "mask_png": mask }));
        }
        let mut request = json!({
            "type": "predict",
            "id": self.calls,
            "scene_id": obs.scene_id,
            "view": obs.view,
            "rgb_png": rgb,
            "depth_npy": depth,
            "intrinsics": { "width": w, "height": h, "fx": k.fx_px, "fy": k.fy_px, "cx": k.cx_px, "cy": k.cy_px },
            "world_from_camera": obs.world_from_camera,
            "objects": objects,
        });
        if let Some(f) = &self.frame {
            request["sequence"] = json!({
                "id": f.sequence,
                "frame_index": f.frame_index,
                "frames": f.frames,
                "timestamp_s": f.timestamp_s,
            });
        }
        Ok(request)
    }
}

fn truncate(s: &str) -> String {
    if s.chars().count() > 160 {
        format!("{}…", s.chars().take(160).collect::<String>())
    } else {
        s.to_owned()
    }
}

/// Parses one object of a `prediction` reply.
pub fn parse_object(v: &Value) -> Result<PoseEstimate, (Option<u32>, String)> {
    // An id past u32 is no instance (never wrapped onto one that is).
    let id = v["instance_id"].as_u64().and_then(|x| u32::try_from(x).ok());
    let fail = |m: String| (id, m);
    let instance_id = id.ok_or_else(|| {
        fail(format!(
            "instance_id {} is not an instance id (0 to 2^32 - 1)",
            truncate(&v["instance_id"].to_string())
        ))
    })?;
    let num = |x: &Value, what: &str| {
        x.as_f64()
            .filter(|f| f.is_finite())
            .ok_or_else(|| fail(format!("{what} is not a finite number: {x}")))
    };
    let r = v["R"].as_array().filter(|a| a.len() == 3).ok_or_else(|| fail("R must be 3 rows".into()))?;
    let mut m = Matrix3::zeros();
    for (i, row) in r.iter().enumerate() {
        let row = row
            .as_array()
            .filter(|a| a.len() == 3)
            .ok_or_else(|| fail(format!("R[{i}] must have 3 numbers")))?;
        for (j, x) in row.iter().enumerate() {
            m[(i, j)] = num(x, &format!("R[{i}][{j}]"))?;
        }
    }
    let rotation = check_rotation(&m).map_err(|e| fail(format!("R is not a rotation: {e}")))?;
    let vec3 = |key: &str| -> Result<Vector3<f64>, (Option<u32>, String)> {
        let a = v[key]
            .as_array()
            .filter(|a| a.len() == 3)
            .ok_or_else(|| fail(format!("{key} must be 3 numbers")))?;
        Ok(Vector3::new(num(&a[0], key)?, num(&a[1], key)?, num(&a[2], key)?))
    };
    let t = vec3("t_m")?;
    let size = vec3("size_m")?;
    let score = match &v["score"] {
        Value::Null => 1.0,
        s => num(s, "score")?,
    };
    let estimate =
        PoseEstimate { instance_id, camera_from_object: Pose::new(rotation, t), size_m: size, score };
    validate(&estimate).map_err(|e| fail(e.to_string()))?;
    Ok(estimate)
}

impl PosePredictor for ExecPredictor {
    fn id(&self) -> &str {
        &self.id
    }

    fn events(&self) -> Vec<String> {
        self.events.clone()
    }

    /// Tracking mode: the request carries the frame's `sequence` (extension `tracking` 1).
    fn predict_frame(&mut self, obs: &Observation, frame: &posebench_core::SequenceFrame) -> Vec<Prediction> {
        self.frame = Some(frame.clone());
        let out = self.predict(obs);
        self.frame = None;
        out
    }

    fn predict(&mut self, obs: &Observation) -> Vec<Prediction> {
        self.calls += 1;
        let fail_all = |message: String| -> Vec<Prediction> {
            obs.objects
                .iter()
                .map(|q| Err(PredictError::Failed { instance_id: q.instance_id, message: message.clone() }))
                .collect()
        };
        if obs.objects.is_empty() {
            return Vec::new();
        }
        // A predictor that has used up its restarts gets no more frames (nor their files written).
        if let Some(m) = self.given_up() {
            return fail_all(m);
        }
        let request = match self.write_frame(obs) {
            Ok(r) => r,
            Err(e) => return fail_all(e),
        };
        // Up to one retry after a restart when the link breaks.
        for _attempt in 0..2 {
            if self.link.is_none() {
                if let Some(m) = self.given_up() {
                    return fail_all(m);
                }
                if let Err(e) = self.connect() {
                    self.events.push(format!("start failed: {e}"));
                    tracing::warn!(predictor = %self.id, "start failed: {e}");
                    self.disconnect();
                    self.restarts += 1;
                    self.last_error = e;
                    continue;
                }
            }
            match self.call(&request) {
                Ok(reply) => return self.interpret(obs, &reply),
                Err(CallError::Garbage(e)) => {
                    self.events.push(format!("call {}: {e}", self.calls));
                    return obs
                        .objects
                        .iter()
                        .map(|q| {
                            Err(PredictError::Invalid { instance_id: q.instance_id, problem: e.clone() })
                        })
                        .collect();
                }
                Err(CallError::Transport(e)) => {
                    self.events.push(format!("call {} failed: {e}; restarting", self.calls));
                    tracing::warn!(predictor = %self.id, "call failed: {e}; restarting");
                    self.disconnect();
                    self.restarts += 1;
                    self.last_error = e;
                }
            }
        }
        fail_all(self.last_error.clone())
    }
}

impl ExecPredictor {
    fn interpret(&mut self, obs: &Observation, reply: &Value) -> Vec<Prediction> {
        let asked: Vec<u32> = obs.objects.iter().map(|q| q.instance_id).collect();
        let (predictions, events) = interpret_reply(reply, &asked, self.calls);
        self.events.extend(events);
        predictions
    }
}

/// One reply line as JSON, or why it is not (naming NaN and Infinity, which JSON has no numbers for).
fn parse_line(line: &str) -> Result<Value, String> {
    let text = line.trim();
    serde_json::from_str(text).map_err(|e| {
        let hint = if text.contains("NaN") || text.contains("Infinity") {
            "the reply contains NaN or Infinity, which are not JSON numbers (a non-finite prediction)"
        } else {
            "garbage reply"
        };
        format!("{hint} ({e}): {}", truncate(text))
    })
}

/// What a reply line to request `call` says of the objects `asked` for: one prediction or failure
/// per asked id, in order, and the events worth recording (predictions for ids not asked for).
/// A line that is not JSON makes every object invalid. (The exec predictor's reading of a reply,
/// public for the fuzz tests.)
pub fn reply_predictions(line: &str, asked: &[u32], call: u64) -> (Vec<Prediction>, Vec<String>) {
    match parse_line(line) {
        Ok(reply) => interpret_reply(&reply, asked, call),
        Err(problem) => (
            asked
                .iter()
                .map(|&id| Err(PredictError::Invalid { instance_id: id, problem: problem.clone() }))
                .collect(),
            Vec::new(),
        ),
    }
}

fn interpret_reply(reply: &Value, asked: &[u32], call: u64) -> (Vec<Prediction>, Vec<String>) {
    let fail = |id: u32, m: &str| Err(PredictError::Invalid { instance_id: id, problem: m.to_owned() });
    let all = |f: &dyn Fn(u32) -> Prediction| -> (Vec<Prediction>, Vec<String>) {
        (asked.iter().map(|&id| f(id)).collect(), Vec::new())
    };
    match reply["type"].as_str() {
        Some("prediction") => {}
        Some("error") => {
            let m = reply["message"].as_str().unwrap_or("error").to_owned();
            return all(&|id| Err(PredictError::Failed { instance_id: id, message: m.clone() }));
        }
        _ => {
            let m = format!("unexpected reply: {}", truncate(&reply.to_string()));
            return all(&|id| fail(id, &m));
        }
    }
    if reply["id"].as_u64() != Some(call) {
        let m = format!("reply id {} does not match request {call}", reply["id"]);
        return all(&|id| fail(id, &m));
    }
    let mut by_id = std::collections::BTreeMap::new();
    let mut stray = Vec::new();
    for o in reply["objects"].as_array().map(Vec::as_slice).unwrap_or(&[]) {
        match parse_object(o) {
            Ok(e) => {
                by_id.insert(e.instance_id, Ok(e));
            }
            Err((Some(id), m)) => {
                by_id.insert(id, Err(m));
            }
            Err((None, m)) => stray.push(m),
        }
    }
    // Objects the predictor declined, each with its reason (optional `failures` of the reply).
    let mut declined = std::collections::BTreeMap::new();
    for f in reply["failures"].as_array().map(Vec::as_slice).unwrap_or(&[]) {
        match (f["instance_id"].as_u64().and_then(|x| u32::try_from(x).ok()), f["message"].as_str()) {
            (Some(id), Some(m)) if !by_id.contains_key(&id) => {
                declined.insert(id, truncate(m));
            }
            _ => stray.push(format!("a malformed entry of failures: {}", truncate(&f.to_string()))),
        }
    }
    let unknown: Vec<String> = by_id.keys().filter(|id| !asked.contains(id)).map(u32::to_string).collect();
    let mut events = Vec::new();
    if !unknown.is_empty() {
        events.push(format!(
            "call {call}: predictions for {} unknown instance ids ignored ({})",
            unknown.len(),
            unknown.join(", ")
        ));
    }
    let predictions = asked
        .iter()
        .map(|&id| match by_id.remove(&id) {
            Some(Ok(e)) => Ok(e),
            Some(Err(m)) => fail(id, &m),
            None if declined.contains_key(&id) => Err(PredictError::Failed {
                instance_id: id,
                message: format!("the predictor declined: {}", declined[&id]),
            }),
            None => Err(PredictError::Failed {
                instance_id: id,
                message: if stray.is_empty() {
                    "no prediction for this instance".into()
                } else {
                    format!("no prediction ({})", stray.join("; "))
                },
            }),
        })
        .collect();
    (predictions, events)
}

impl Drop for ExecPredictor {
    fn drop(&mut self) {
        if let Some(Link::Process { stdin, .. }) = self.link.as_mut() {
            let _ = stdin.write_all(b"{\"type\":\"bye\"}\n");
        }
        self.disconnect();
    }
}
