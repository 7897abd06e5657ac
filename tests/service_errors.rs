//! Bad input and overload against real servers on loopback: every malformed request is answered
//! with INVALID_ARGUMENT / HTTP 400 naming the field, a full queue with RESOURCE_EXHAUSTED / 429,
//! and the server stays healthy afterwards.

use bytes::{Buf, BufMut};
use cogniplan::service::CoreConfig;
use cogniplan::service::api;
use cogniplan::service::proto as pb;
use cogniplan::service::sample::{exploration_request, to_proto};
use cogniplan::service::server::{RunningServer, start};
use pb::planner_client::PlannerClient;
use prost::Message;
use tokio::net::TcpListener;
use tonic::Code;
use tonic::codec::{Codec, DecodeBuf, Decoder, EncodeBuf, Encoder};
use tonic::transport::Channel;

async fn server(cfg: CoreConfig) -> RunningServer {
    let g = TcpListener::bind("127.0.0.1:0").await.expect("bind grpc");
    let h = TcpListener::bind("127.0.0.1:0").await.expect("bind http");
    start(cfg, Some(g), Some(h)).await.expect("server starts")
}

fn cfg() -> CoreConfig {
    CoreConfig {
        no_models: true,
        max_cells: 200_000,
        ..CoreConfig::default()
    }
}

async fn channel(s: &RunningServer) -> Channel {
    Channel::from_shared(format!("http://{}", s.grpc_addr.expect("grpc")))
        .expect("uri")
        .connect()
        .await
        .expect("connect")
}

fn url(s: &RunningServer, p: &str) -> String {
    format!("http://{}{}", s.http_addr.expect("http"), p)
}

fn good() -> api::PlanRequest {
    exploration_request("generated:room:1000000", 3, "nearest").expect("sample")
}

/// Bad requests: (name, field the error must name, mutation).
fn bad_requests() -> Vec<(&'static str, &'static str, api::PlanRequest)> {
    let g = good();
    let occupied = {
        let d = g.grid.data.as_ref().expect("data");
        let i = d.iter().position(|&v| v == 100).expect("an occupied cell");
        let (x, y) = (i % g.grid.width as usize, i / g.grid.width as usize);
        api::Pose {
            x: (x as f64 + 0.5) * g.grid.resolution,
            y: (y as f64 + 0.5) * g.grid.resolution,
            yaw: 0.0,
        }
    };
    let mut v = Vec::new();
    let mut r = g.clone();
    r.grid.data.as_mut().expect("data").pop();
    v.push(("cell count not width x height", "grid.data", r));
    let mut r = g.clone();
    r.pose.x = -5.0;
    v.push(("pose outside the map", "pose", r));
    let mut r = g.clone();
    r.pose = occupied;
    v.push(("pose in an obstacle", "pose", r));
    let mut r = g.clone();
    r.planner = "teleport".into();
    v.push(("unknown planner", "planner", r));
    let mut r = g.clone();
    r.grid.resolution = 0.0;
    v.push(("zero resolution", "grid.resolution", r));
    let mut r = g.clone();
    r.grid.resolution = -0.4;
    v.push(("negative resolution", "grid.resolution", r));
    // Cell sizes no planner radius fits in (finer than 1 mm, coarser than 10 m).
    let mut r = g.clone();
    r.grid.resolution = 1e-9;
    v.push(("nanometre cells", "grid.resolution", r));
    let mut r = g.clone();
    r.grid.resolution = 1e3;
    v.push(("kilometre cells", "grid.resolution", r));
    let mut r = g.clone();
    r.grid.width = 500;
    r.grid.height = 500;
    r.grid.data = Some(vec![-1; 250_000]);
    v.push(("oversize grid", "grid.width", r));
    let mut r = g.clone();
    r.n_predictions = 8;
    v.push(("too many predictions", "n_predictions", r));
    let mut r = g.clone();
    r.goal = Some(api::Point {
        x: g.pose.x,
        y: g.pose.y,
    });
    v.push(("a goal for exploration", "goal", r));
    // Layouts and P(free) asked for while no prediction is run (they came back empty).
    let mut r = g.clone();
    r.extras.predictions = true;
    v.push(("layouts without predictions", "extras.predictions", r));
    let mut r = g.clone();
    r.extras.probability = true;
    v.push(("P(free) without predictions", "extras.probability", r));
    let mut r = g.clone();
    r.goal_tolerance = 0.5;
    v.push(("a goal tolerance for exploration", "goal_tolerance", r));
    let mut r = g.clone();
    r.goal_tolerance = -1.0;
    v.push(("a negative goal tolerance", "goal_tolerance", r));
    let mut r = g.clone();
    r.robot_radius = -0.3;
    v.push(("a negative robot radius", "robot_radius", r));
    v
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_invalid_argument_naming_the_field() {
    let s = server(cfg()).await;
    let mut client = PlannerClient::new(channel(&s).await);
    let http = reqwest::Client::new();
    for (name, field, req) in bad_requests() {
        let e = client.plan(to_proto(&req)).await.expect_err(name);
        assert_eq!(e.code(), Code::InvalidArgument, "{name}: {e:?}");
        assert!(
            e.message().starts_with(&format!("{field}:")),
            "{name}: '{}'",
            e.message()
        );
        let r = http
            .post(url(&s, "/v1/plan"))
            .json(&req)
            .send()
            .await
            .expect("send");
        assert_eq!(r.status(), 400, "{name}");
        let body: api::ErrorBody = r.json().await.expect("error body");
        assert_eq!(body.field.as_deref(), Some(field), "{name}: {body:?}");
    }
    // NaN and infinite poses: gRPC carries them; JSON cannot, so HTTP sees malformed JSON.
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut m = to_proto(&good());
        m.pose = Some(pb::Pose {
            x: bad,
            y: 1.0,
            yaw: 0.0,
        });
        let e = client.plan(m).await.expect_err("non-finite pose");
        assert_eq!(e.code(), Code::InvalidArgument);
        assert!(e.message().starts_with("pose:"), "{}", e.message());
    }
    let mut m = to_proto(&good());
    m.pose = None;
    let e = client.plan(m).await.expect_err("no pose");
    assert!(e.message().starts_with("pose:"), "{}", e.message());
    // Malformed JSON, wrong types and a JSON infinity.
    for body in [
        "{\"grid\": ",
        "not json",
        "{\"grid\": {\"resolution\": 0.4}, \"pose\": {\"x\": \"left\", \"y\": 0}}",
        "{\"grid\": {\"resolution\": 0.4}, \"pose\": {\"x\": 1e999, \"y\": 0}}",
    ] {
        let r = http
            .post(url(&s, "/v1/plan"))
            .header("content-type", "application/json")
            .body(body)
            .send()
            .await
            .expect("send");
        assert_eq!(r.status(), 400, "{body}");
        let e: api::ErrorBody = r.json().await.expect("error body");
        assert_eq!(e.field.as_deref(), Some("body"));
    }
    // Garbage protobuf bytes, and a truncated message, on the unary and the streaming call.
    let valid = to_proto(&good()).encode_to_vec();
    for (name, bytes) in [
        ("garbage", vec![0xff, 0xff, 0xff, 0x0f, 0x01, 0x02]),
        ("truncated", valid[..valid.len() / 2].to_vec()),
    ] {
        let mut raw = tonic::client::Grpc::new(channel(&s).await);
        raw.ready().await.expect("ready");
        let path = "/cogniplan.v1.Planner/Plan".parse().expect("path");
        let e = raw
            .unary(tonic::Request::new(bytes.clone()), path, RawCodec)
            .await
            .expect_err(name);
        assert_eq!(e.code(), Code::InvalidArgument, "{name}: {e:?}");
        raw.ready().await.expect("ready");
        let path = "/cogniplan.v1.Planner/StreamPlan".parse().expect("path");
        let out = raw
            .streaming(
                tonic::Request::new(tokio_stream::once(bytes)),
                path,
                RawCodec,
            )
            .await;
        let code = match out {
            Err(e) => e.code(),
            Ok(resp) => {
                let mut st = resp.into_inner();
                match st.message().await {
                    Err(e) => e.code(),
                    Ok(m) => panic!("{name} stream message answered with {m:?}"),
                }
            }
        };
        assert_eq!(code, Code::InvalidArgument, "{name} on the stream");
    }
    // A stream that the client cuts off after one message ends its session.
    {
        let (tx, rx) = tokio::sync::mpsc::channel(1);
        tx.send(to_proto(&good())).await.expect("send");
        let mut st = client
            .stream_plan(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
            .expect("stream")
            .into_inner();
        let first = st.message().await.expect("ok").expect("a response");
        assert!(!first.session.is_empty());
        drop(tx);
        drop(st);
    }
    // Still healthy.
    let ok = client
        .plan(to_proto(&good()))
        .await
        .expect("a good request after the bad ones");
    assert_eq!(ok.into_inner().status, pb::Status::Moving as i32);
    let r = http.get(url(&s, "/healthz")).send().await.expect("healthz");
    assert_eq!(r.status(), 200);
    s.shutdown().await.expect("clean shutdown");
}

/// An HTTP/2 client's preface and an empty SETTINGS frame.
const H2_PREFACE: &[u8] = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n\x00\x00\x00\x04\x00\x00\x00\x00\x00";

/// An HTTP/2 peer that stops answering (a robot off the network: its pings go unacknowledged)
/// is disconnected after the keepalive interval and timeout, on the gRPC port and on HTTP/2 to
/// the HTTP port; without pings such a connection stays open for good.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unresponsive_http2_peers_are_disconnected() {
    use tokio::io::AsyncWriteExt;
    let s = server(CoreConfig {
        keepalive_s: 1,
        ..cfg()
    })
    .await;
    for addr in [s.grpc_addr.expect("grpc"), s.http_addr.expect("http")] {
        let mut c = tokio::net::TcpStream::connect(addr).await.expect("connect");
        // The client preface and an empty SETTINGS frame; then nothing, not even a PING ack.
        c.write_all(H2_PREFACE).await.expect("send the preface");
        let t0 = std::time::Instant::now();
        let got = read_until_closed(&mut c).await;
        let waited = t0.elapsed();
        assert!(!got.is_empty(), "{addr}: the server's SETTINGS came first");
        assert!(
            waited < std::time::Duration::from_secs(15),
            "{addr}: {waited:?}"
        );
    }
    // Without pings the same peer stays connected (3 s here; for good in fact).
    let quiet = server(CoreConfig {
        keepalive_s: 0,
        ..cfg()
    })
    .await;
    let mut c = tokio::net::TcpStream::connect(quiet.grpc_addr.expect("grpc"))
        .await
        .expect("connect");
    c.write_all(H2_PREFACE).await.expect("send the preface");
    let until = tokio::time::Instant::now() + std::time::Duration::from_secs(3);
    let mut buf = [0u8; 4096];
    loop {
        use tokio::io::AsyncReadExt;
        match tokio::time::timeout_at(until, c.read(&mut buf)).await {
            Err(_) => break,
            Ok(Ok(n)) => assert!(n > 0, "closed without keepalive"),
            Ok(Err(e)) => panic!("closed without keepalive: {e}"),
        }
    }
    drop(c);
    quiet.shutdown().await.expect("clean shutdown");
    // A live client answers the pings: its stream's second message, 3 s after the first, is
    // served on the same stream.
    let (tx, rx) = tokio::sync::mpsc::channel(2);
    let mut st = PlannerClient::new(channel(&s).await)
        .stream_plan(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .expect("stream")
        .into_inner();
    tx.send(to_proto(&good())).await.expect("first message");
    st.message().await.expect("first").expect("a decision");
    tokio::time::sleep(std::time::Duration::from_secs(3)).await;
    tx.send(to_proto(&good())).await.expect("second message");
    st.message()
        .await
        .expect("the stream is still open")
        .expect("a second decision");
    drop(tx);
    assert!(st.message().await.expect("the stream ends").is_none());
    s.shutdown().await.expect("clean shutdown");
}

/// An open gRPC stream does not hold the shutdown: it ends with UNAVAILABLE saying why, and
/// the server stops (without this the shutdown waited for the robot to hang up).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_open_stream_ends_when_the_server_shuts_down() {
    let s = server(cfg()).await;
    let (tx, rx) = tokio::sync::mpsc::channel(2);
    let mut st = PlannerClient::new(channel(&s).await)
        .stream_plan(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .expect("stream")
        .into_inner();
    tx.send(to_proto(&good())).await.expect("first message");
    st.message().await.expect("first").expect("a decision");
    let stopping = tokio::spawn(s.shutdown());
    let e = tokio::time::timeout(std::time::Duration::from_secs(20), st.message())
        .await
        .expect("the stream ends before 20 s")
        .expect_err("ended by the server");
    assert_eq!(e.code(), Code::Unavailable, "{e:?}");
    assert!(e.message().contains("shutting down"), "{e:?}");
    tokio::time::timeout(std::time::Duration::from_secs(20), stopping)
        .await
        .expect("the server stops before 20 s while the client keeps its end open")
        .expect("join")
        .expect("clean shutdown");
    drop(tx);
}

/// A stream whose first message fails leaves no session behind (the client never got its id):
/// with room for two streams, five failed opens over HTTP and gRPC still leave room for two
/// good ones. Later messages must keep the stream's planner and grid, and a changed grid is
/// named as such even when the pose no longer fits in it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn failed_stream_opens_leave_no_session_and_streams_keep_their_planner() {
    let s = server(CoreConfig {
        max_sessions: 2,
        ..cfg()
    })
    .await;
    let http = reqwest::Client::new();
    let mut client = PlannerClient::new(channel(&s).await);
    let mut no_goal = good();
    no_goal.task = api::TaskName::Navigate;
    no_goal.planner = "astar".into();
    let mut too_many = good();
    too_many.n_predictions = 8;
    for (bad, field) in [
        (&no_goal, "goal"),
        (&too_many, "n_predictions"),
        (&no_goal, "goal"),
    ] {
        let r = http
            .post(url(&s, "/v1/streams"))
            .json(bad)
            .send()
            .await
            .expect("send");
        assert_eq!(r.status(), 400);
        let e: api::ErrorBody = r.json().await.expect("error body");
        assert_eq!(e.field.as_deref(), Some(field), "{e:?}");
    }
    for _ in 0..2 {
        let mut st = client
            .stream_plan(tokio_stream::once(to_proto(&no_goal)))
            .await
            .expect("stream")
            .into_inner();
        let e = st.message().await.expect_err("no goal");
        assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
    }
    // Both good streams open: the failed ones took no room.
    let mut ids = Vec::new();
    for _ in 0..2 {
        let r = http
            .post(url(&s, "/v1/streams"))
            .json(&good())
            .send()
            .await
            .expect("send");
        assert_eq!(r.status(), 200, "{:?}", r.text().await);
        let p: api::PlanResponse = r.json().await.expect("plan");
        ids.push(p.session);
    }
    let next = |req: api::PlanRequest| {
        let (http, u) = (http.clone(), url(&s, &format!("/v1/streams/{}", ids[0])));
        async move { http.post(u).json(&req).send().await.expect("send") }
    };
    let mut other_planner = good();
    other_planner.planner = "utility".into();
    let mut other_grid = good();
    let w = other_grid.grid.width as usize;
    other_grid.grid.height = 1;
    other_grid.grid.data.as_mut().expect("data").truncate(w);
    for (req, field, needle) in [
        (other_planner, "planner", "this stream plans with nearest"),
        (other_grid, "grid", "every message must keep it"),
    ] {
        let r = next(req).await;
        assert_eq!(r.status(), 400);
        let e: api::ErrorBody = r.json().await.expect("error body");
        assert_eq!(e.field.as_deref(), Some(field), "{e:?}");
        assert!(e.message.contains(needle), "{e:?}");
    }
    assert_eq!(next(good()).await.status(), 200, "the same planner by name");
    s.shutdown().await.expect("clean shutdown");
}

/// A simulator navigation episode whose goal cannot be reached from its start is refused on
/// `goal` (it would run to its step limit, with no distance to reward); one in the start's
/// room opens. An exploration episode given a goal is refused on `goal` too.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_simulator_goal_that_cannot_be_reached_is_refused() {
    let s = server(cfg()).await;
    let http = reqwest::Client::new();
    // Two 10x10 rooms side by side, walled apart.
    let (w, h) = (23usize, 12usize);
    let data: Vec<i64> = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let wall = x == 0 || y == 0 || x == w - 1 || y == h - 1 || x == 11;
            if wall { 100 } else { 0 }
        })
        .collect();
    let reset = |goal_x: i32| {
        let body = serde_json::json!({
            "map": {"width": w, "height": h, "resolution": 0.4, "data": data},
            "task": "navigate",
            "start": {"x": 3, "y": 5},
            "goal": {"x": goal_x, "y": 5},
        });
        http.post(url(&s, "/v1/simulator/reset")).json(&body).send()
    };
    let r = reset(17).await.expect("send");
    assert_eq!(r.status(), 400);
    let e: api::ErrorBody = r.json().await.expect("error body");
    assert_eq!(e.field.as_deref(), Some("goal"), "{e:?}");
    assert!(
        e.message
            .contains("cannot be reached from the start (3, 5)"),
        "{e:?}"
    );
    let r = reset(8).await.expect("send");
    assert_eq!(r.status(), 200, "{:?}", r.text().await);
    // An exploration episode with a goal is refused on `goal` (the goal would be ignored).
    let r = http
        .post(url(&s, "/v1/simulator/reset"))
        .json(&serde_json::json!({"map_kind": "room", "seed": 3, "goal": {"x": 8, "y": 5}}))
        .send()
        .await
        .expect("send");
    assert_eq!(r.status(), 400);
    let e: api::ErrorBody = r.json().await.expect("error body");
    assert_eq!(e.field.as_deref(), Some("goal"), "{e:?}");
    s.shutdown().await.expect("clean shutdown");
}

/// A request body that stops arriving ends its request after the default deadline (0.5 s here)
/// with a 408 naming the body, instead of holding the connection open.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_body_is_answered_after_the_deadline() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let s = server(CoreConfig {
        deadline_ms: 500,
        ..cfg()
    })
    .await;
    let mut c = tokio::net::TcpStream::connect(s.http_addr.expect("http"))
        .await
        .expect("connect");
    c.write_all(
        b"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n\
          Content-Length: 1000\r\n\r\n{\"a\":",
    )
    .await
    .expect("send a partial request");
    let mut answer = vec![0u8; 4096];
    let n = tokio::time::timeout(std::time::Duration::from_secs(20), c.read(&mut answer))
        .await
        .expect("an answer before 20 s")
        .expect("read");
    let text = String::from_utf8_lossy(&answer[..n]);
    // 408 with kind "deadline": a timeout a client may retry, not a malformed request.
    assert!(text.starts_with("HTTP/1.1 408"), "{text}");
    assert!(text.contains("\"field\":\"body\""), "{text}");
    assert!(text.contains("\"error\":\"deadline\""), "{text}");
    assert!(text.contains("stopped arriving for 500 ms"), "{text}");
    s.shutdown().await.expect("clean shutdown");
}

/// A body over the server's limit is 413 on `body`, and the message says the limit.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_over_the_limit_says_the_limit() {
    let s = server(CoreConfig {
        max_body_bytes: 2000,
        ..cfg()
    })
    .await;
    let r = reqwest::Client::new()
        .post(url(&s, "/v1/plan"))
        .json(&good())
        .send()
        .await
        .expect("send");
    assert_eq!(r.status(), 413);
    let e: api::ErrorBody = r.json().await.expect("error body");
    assert_eq!(
        (e.error.as_str(), e.field.as_deref()),
        ("too_large", Some("body"))
    );
    assert!(
        e.message
            .contains("this server takes bodies up to 2000 bytes (--max-body-bytes)"),
        "{e:?}"
    );
    s.shutdown().await.expect("clean shutdown");
}

/// Reads from `c` until the server closes it; returns what came.
async fn read_until_closed(c: &mut tokio::net::TcpStream) -> String {
    use tokio::io::AsyncReadExt;
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    let until = tokio::time::Instant::now() + std::time::Duration::from_secs(20);
    loop {
        let read = tokio::time::timeout_at(until, c.read(&mut buf))
            .await
            .expect("the server closes the connection before 20 s");
        match read {
            Ok(0) | Err(_) => break,
            Ok(n) => got.extend_from_slice(&buf[..n]),
        }
    }
    String::from_utf8_lossy(&got).into_owned()
}

/// A client that stalls inside a request's headers, and an idle keep-alive connection, are
/// closed after the header timeout, and other clients are served meanwhile.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stalled_headers_and_idle_connections_are_closed_after_the_header_timeout() {
    use tokio::io::AsyncWriteExt;
    let s = server(CoreConfig {
        header_timeout_s: 1,
        ..cfg()
    })
    .await;
    let addr = s.http_addr.expect("http");
    let t0 = std::time::Instant::now();

    // Half a header block, then nothing.
    let mut stalled = tokio::net::TcpStream::connect(addr).await.expect("connect");
    stalled
        .write_all(b"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Ty")
        .await
        .expect("send half a header");
    // One whole request on a keep-alive connection, then nothing.
    let mut idle = tokio::net::TcpStream::connect(addr).await.expect("connect");
    idle.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        .await
        .expect("send a request");
    // Meanwhile another client is answered.
    // (No pooled connections: one the server closed could be reused as it closes.)
    let client = reqwest::Client::builder()
        .pool_max_idle_per_host(0)
        .build()
        .expect("client");
    for _ in 0..5 {
        let r = client
            .get(url(&s, "/healthz"))
            .send()
            .await
            .expect("healthz");
        assert_eq!(r.status(), 200);
        tokio::time::sleep(std::time::Duration::from_millis(400)).await;
    }

    let text = read_until_closed(&mut stalled).await;
    assert!(!text.contains("200 OK"), "{text}");
    let text = read_until_closed(&mut idle).await;
    assert!(text.starts_with("HTTP/1.1 200"), "{text}");
    let waited = t0.elapsed();
    assert!(waited < std::time::Duration::from_secs(10), "{waited:?}");
    s.shutdown().await.expect("clean shutdown");
}

/// CRC-32 of PNG chunks (ISO 3309), to write a PNG header by hand.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 == 1 {
                (c >> 1) ^ 0xedb8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A PNG whose header says `w` x `h` grey pixels, with almost no pixel data after it.
fn png_header_only(w: u32, h: u32) -> Vec<u8> {
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8], data: &[u8]| {
        png.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let body = [kind, data].concat();
        png.extend_from_slice(&body);
        png.extend_from_slice(&crc32(&body).to_be_bytes());
    };
    let ihdr = [&w.to_be_bytes()[..], &h.to_be_bytes()[..], &[8, 0, 0, 0, 0]].concat();
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &[0x78, 0x9c]);
    chunk(b"IEND", &[]);
    png
}

/// `png_base64` grids: the size is read from the header and checked before any pixel is decoded
/// (a small PNG can hold a huge image), only PNG is taken, and cells sent both ways are refused.
/// A proper PNG of the same grid is planned on as the int8 cells are.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn png_grids_are_sized_from_their_header_and_must_be_png() {
    use base64::Engine;
    let s = server(cfg()).await;
    let http = reqwest::Client::new();
    let b64 = |b: &[u8]| base64::engine::general_purpose::STANDARD.encode(b);
    let g = good();
    // The good request's grid as a belief PNG (255 free, 127 unknown, 0 occupied).
    let (w, h) = (g.grid.width, g.grid.height);
    let px: Vec<u8> = g
        .grid
        .data
        .as_ref()
        .expect("data")
        .iter()
        .map(|&v| match v {
            -1 => 127,
            v if v >= 65 => 0,
            _ => 255,
        })
        .collect();
    let img = image::GrayImage::from_raw(w, h, px).expect("image");
    let encode = |format: image::ImageFormat| {
        // GIF takes colour only.
        let pic = image::DynamicImage::ImageLuma8(img.clone());
        let pic = if format == image::ImageFormat::Gif {
            image::DynamicImage::ImageRgba8(pic.to_rgba8())
        } else {
            pic
        };
        let mut out = std::io::Cursor::new(Vec::new());
        pic.write_to(&mut out, format).expect("encode");
        out.into_inner()
    };
    let with_png = |bytes: &[u8], keep_data: bool| {
        let mut r = g.clone();
        r.grid.png_base64 = Some(b64(bytes));
        if !keep_data {
            r.grid.data = None;
            (r.grid.width, r.grid.height) = (0, 0);
        }
        r
    };
    let post = |r: api::PlanRequest| {
        let http = http.clone();
        let u = url(&s, "/v1/plan");
        async move { http.post(u).json(&r).send().await.expect("send") }
    };
    let refused = |field: &'static str, needle: &'static str| {
        move |body: api::ErrorBody| {
            assert_eq!(body.field.as_deref(), Some(field), "{body:?}");
            assert!(body.message.contains(needle), "{needle}: {body:?}");
        }
    };
    for (name, req, check) in [
        (
            "20000x20000 header",
            with_png(&png_header_only(20_000, 20_000), false),
            refused(
                "grid.png",
                "400000000 cells, more than this server's limit of 200000",
            ),
        ),
        (
            "a GIF",
            with_png(&encode(image::ImageFormat::Gif), false),
            refused("grid.png", "not a PNG"),
        ),
        (
            "data and PNG",
            with_png(&encode(image::ImageFormat::Png), true),
            refused("grid.data", "not both"),
        ),
    ] {
        let r = post(req).await;
        assert_eq!(r.status(), 400, "{name}");
        check(r.json().await.expect("error body"));
    }
    let by_png: api::PlanResponse = {
        let r = post(with_png(&encode(image::ImageFormat::Png), false)).await;
        assert_eq!(r.status(), 200);
        r.json().await.expect("plan")
    };
    let by_data: api::PlanResponse = post(g.clone()).await.json().await.expect("plan");
    assert_eq!(by_png.waypoint, by_data.waypoint);
    // Over gRPC too, cells and a PNG together are refused (the PNG was used, the cells ignored).
    let mut both = to_proto(&g);
    both.grid.as_mut().expect("grid").png = encode(image::ImageFormat::Png);
    let e = PlannerClient::new(channel(&s).await)
        .plan(both)
        .await
        .expect_err("cells and a PNG");
    assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
    assert!(
        e.message()
            .starts_with("grid.data: send the cells as data or as png, not both"),
        "{e:?}"
    );
    s.shutdown().await.expect("clean shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sixteen_clients_fifty_requests_each() {
    let s = server(cfg()).await;
    let req = to_proto(&good());
    let ch = channel(&s).await;
    let mut tasks = Vec::new();
    for _ in 0..16 {
        let mut c = PlannerClient::new(ch.clone());
        let req = req.clone();
        tasks.push(tokio::spawn(async move {
            let mut ok = 0;
            for _ in 0..50 {
                if c.plan(req.clone()).await.is_ok() {
                    ok += 1;
                }
            }
            ok
        }));
    }
    let mut total = 0;
    for t in tasks {
        total += t.await.expect("client task");
    }
    assert_eq!(total, 16 * 50);
    s.shutdown().await.expect("clean shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_queue_answers_429_and_resource_exhausted() {
    let s = server(CoreConfig {
        no_models: true,
        max_concurrent: 1,
        max_queue: 1,
        ..CoreConfig::default()
    })
    .await;
    // A big grid keeps the single worker busy for a while per request.
    let big = big_request(4);
    let http = reqwest::Client::new();
    let mut tasks = Vec::new();
    for _ in 0..12 {
        let http = http.clone();
        let u = url(&s, "/v1/plan");
        let body = big.clone();
        tasks.push(tokio::spawn(async move {
            http.post(u)
                .json(&body)
                .send()
                .await
                .map(|r| r.status().as_u16())
        }));
    }
    let mut codes = Vec::new();
    for t in tasks {
        let r = tokio::time::timeout(std::time::Duration::from_secs(120), t)
            .await
            .expect("no request hangs")
            .expect("task");
        codes.push(r.expect("response"));
    }
    assert!(codes.contains(&429), "some requests are refused: {codes:?}");
    assert!(codes.contains(&200), "some are served: {codes:?}");
    assert!(codes.iter().all(|&c| c == 200 || c == 429), "{codes:?}");
    // The same over gRPC.
    let ch = channel(&s).await;
    let msg = to_proto(&big);
    let mut tasks = Vec::new();
    for _ in 0..12 {
        let mut c = PlannerClient::new(ch.clone());
        let m = msg.clone();
        tasks.push(tokio::spawn(async move {
            c.plan(m).await.map(|_| ()).map_err(|e| e.code())
        }));
    }
    let mut results = Vec::new();
    for t in tasks {
        results.push(t.await.expect("task"));
    }
    assert!(
        results.contains(&Err(Code::ResourceExhausted)),
        "{results:?}"
    );
    assert!(results.contains(&Ok(())), "{results:?}");
    s.shutdown().await.expect("clean shutdown");
}

/// An outdoor belief tiled `k` x `k` times, so that every request does real work.
fn big_request(k: usize) -> api::PlanRequest {
    let mut big = exploration_request("generated:outdoor:1000004", 2, "utility").expect("sample");
    let (w, h) = (big.grid.width as usize, big.grid.height as usize);
    let d = big.grid.data.take().expect("data");
    let mut tiled = vec![0i64; w * h * k * k];
    for ty in 0..k {
        for y in 0..h {
            for tx in 0..k {
                let dst = (ty * h + y) * w * k + tx * w;
                tiled[dst..dst + w].copy_from_slice(&d[y * w..(y + 1) * w]);
            }
        }
    }
    big.grid.width *= k as u32;
    big.grid.height *= k as u32;
    big.grid.data = Some(tiled);
    big
}

/// A codec that sends raw bytes as the message body and decodes responses as raw bytes.
#[derive(Clone, Default)]
struct RawCodec;

struct RawEnc;
struct RawDec;

impl Encoder for RawEnc {
    type Item = Vec<u8>;
    type Error = tonic::Status;
    fn encode(&mut self, item: Vec<u8>, dst: &mut EncodeBuf<'_>) -> Result<(), tonic::Status> {
        dst.put_slice(&item);
        Ok(())
    }
}

impl Decoder for RawDec {
    type Item = Vec<u8>;
    type Error = tonic::Status;
    fn decode(&mut self, src: &mut DecodeBuf<'_>) -> Result<Option<Vec<u8>>, tonic::Status> {
        let n = src.remaining();
        let mut v = vec![0; n];
        src.copy_to_slice(&mut v);
        Ok(Some(v))
    }
}

impl Codec for RawCodec {
    type Encode = Vec<u8>;
    type Decode = Vec<u8>;
    type Encoder = RawEnc;
    type Decoder = RawDec;
    fn encoder(&mut self) -> RawEnc {
        RawEnc
    }
    fn decoder(&mut self) -> RawDec {
        RawDec
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_passed_deadline_is_deadline_exceeded() {
    let s = server(cfg_big()).await;
    let mut big = big_request(5);
    big.deadline_ms = 1;
    let e = PlannerClient::new(channel(&s).await)
        .plan(to_proto(&big))
        .await
        .expect_err("1 ms is too short");
    assert_eq!(e.code(), Code::DeadlineExceeded, "{e:?}");
    let r = reqwest::Client::new()
        .post(url(&s, "/v1/plan"))
        .json(&big)
        .send()
        .await
        .expect("send");
    assert_eq!(r.status(), 504);
    // Without the deadline the same request is served.
    big.deadline_ms = 0;
    let ok = PlannerClient::new(channel(&s).await)
        .plan(to_proto(&big))
        .await;
    assert!(ok.is_ok(), "{ok:?}");
    s.shutdown().await.expect("clean shutdown");
}

/// A gauge of the server's `/metrics`, e.g. `cogniplan_sessions{kind="stream"}`.
async fn gauge(s: &RunningServer, name: &str) -> i64 {
    let text = reqwest::get(url(s, "/metrics"))
        .await
        .expect("metrics")
        .text()
        .await
        .expect("metrics text");
    text.lines()
        .find_map(|l| l.strip_prefix(name)?.trim().parse().ok())
        .unwrap_or_else(|| panic!("no {name} in {text}"))
}

/// Waits until no request is being computed (work whose deadline passed runs to its end) and
/// the gauge `name` reads `want`; the gauge's value after 60 s otherwise.
async fn settled(s: &RunningServer, name: &str, want: i64) -> i64 {
    let mut v = gauge(s, name).await;
    for _ in 0..600 {
        if gauge(s, "cogniplan_in_flight").await == 0 && v == want {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
        v = gauge(s, name).await;
    }
    v
}

/// Stream opens and simulator resets whose deadline passes while they run, or whose client
/// goes away, leave no session behind when their work finishes (the client never learned the
/// id): the open sessions are exactly the ones whose id was answered.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn work_that_opens_a_session_past_its_deadline_leaves_none() {
    let s = server(cfg_big()).await;
    let http = reqwest::Client::new();
    let mut big = big_request(5);
    big.deadline_ms = 1;
    let r = http
        .post(url(&s, "/v1/streams"))
        .json(&big)
        .send()
        .await
        .expect("send");
    assert_eq!(r.status(), 504);
    let mut st = PlannerClient::new(channel(&s).await)
        .stream_plan(tokio_stream::once(to_proto(&big)))
        .await
        .expect("stream")
        .into_inner();
    let e = st.message().await.expect_err("1 ms is too short");
    assert_eq!(e.code(), Code::DeadlineExceeded, "{e:?}");
    let streams = "cogniplan_sessions{kind=\"stream\"}";
    assert_eq!(settled(&s, streams, 0).await, 0, "streams");
    // A gRPC client that gives up first (its own 20 ms timeout cancels the call; the server's
    // deadline is 30 s) never learns a reset's id either: the cancelled call's work closes it.
    let png = walled_png(3000);
    let mut sim = pb::simulator_client::SimulatorClient::new(channel(&s).await);
    let mut reset = tonic::Request::new(pb::ResetRequest {
        map: Some(pb::Grid {
            resolution: 0.4,
            png,
            ..Default::default()
        }),
        start: Some(pb::Cell { x: 1500, y: 1500 }),
        ..Default::default()
    });
    reset.set_timeout(std::time::Duration::from_millis(20));
    let e = sim.reset(reset).await.expect_err("20 ms is too short");
    assert!(
        matches!(e.code(), Code::DeadlineExceeded | Code::Cancelled),
        "{e:?}"
    );
    let sims = "cogniplan_sessions{kind=\"simulator\"}";
    assert_eq!(
        settled(&s, sims, 0).await,
        0,
        "episodes of clients that left"
    );
    s.shutdown().await.expect("clean shutdown");

    // Resets take the server's default deadline: 1 ms here, on a 1500 x 1500 uploaded map. The
    // map goes as a small PNG, so its body arrives at once (the body timeout is 1 ms too).
    let s = server(CoreConfig {
        deadline_ms: 1,
        ..cfg_big()
    })
    .await;
    use base64::Engine;
    let body = serde_json::json!({
        "map": {
            "resolution": 0.4,
            "png_base64": base64::engine::general_purpose::STANDARD.encode(walled_png(1500)),
        },
        "start": {"x": 700, "y": 700},
    });
    let mut answered = 0;
    for _ in 0..3 {
        let r = http
            .post(url(&s, "/v1/simulator/reset"))
            .json(&body)
            .send()
            .await
            .expect("send");
        match r.status().as_u16() {
            200 => answered += 1,
            // 408: the body itself missed the 1 ms (nothing ran, nothing opened).
            504 | 408 => {}
            other => panic!("{other}: {:?}", r.text().await),
        }
    }
    assert!(answered < 3, "every reset met a 1 ms deadline");
    let sims = "cogniplan_sessions{kind=\"simulator\"}";
    assert_eq!(settled(&s, sims, answered).await, answered);
    s.shutdown().await.expect("clean shutdown");
}

/// A PNG of an n x n room: a wall round the border (black), free inside (white).
fn walled_png(n: u32) -> Vec<u8> {
    let walls = image::GrayImage::from_fn(n, n, |x, y| {
        let wall = x == 0 || y == 0 || x == n - 1 || y == n - 1;
        image::Luma([if wall { 0 } else { 255 }])
    });
    let mut png = std::io::Cursor::new(Vec::new());
    walls
        .write_to(&mut png, image::ImageFormat::Png)
        .expect("encode");
    png.into_inner()
}

fn cfg_big() -> CoreConfig {
    CoreConfig {
        no_models: true,
        ..CoreConfig::default()
    }
}
