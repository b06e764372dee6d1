//! Results published over MQTT as they are stored: one message per stored recording (axle,
//! bench, operating point, verdict, alarms) on `<prefix>/<bench>/recording`, and one per
//! alarm on `<prefix>/<bench>/alarm`, JSON, QoS 1 (at least once). Never samples.
//!
//! Publishing never holds up the monitor: messages go into an outbox that a thread of its own
//! delivers one at a time, each kept until the broker acknowledges it. While the broker is
//! unreachable the outbox fills (up to [`OUTBOX_MESSAGES`]) and the thread reconnects; once
//! the broker is back it sends what waited, in order. The first failure, the recovery, and
//! messages dropped from a full outbox are reported once each through the notice callback.
//! The outbox lives in memory: what a monitor could not deliver before it ends is reported
//! then, not kept.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rumqttc::{Client, Connection, Event, MqttOptions, Packet, QoS, RecvTimeoutError};
use serde_json::json;

use crate::error::{Error, MonitorError, Result};
use crate::monitor::alarms::{Alarm, OperatingPoint};
use crate::monitor::{DiagnosisRow, FileStatus};

/// Messages the outbox holds while the broker is away; later ones are dropped (and counted).
pub const OUTBOX_MESSAGES: usize = 100_000;

/// Port when the URL names none.
pub const DEFAULT_PORT: u16 = 1883;

/// Where to publish: `mqtt://host[:port]/topic-prefix`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MqttTarget {
    /// Broker host.
    pub host: String,
    /// Broker port.
    pub port: u16,
    /// Topic prefix (`axlediag` when the URL has no path).
    pub prefix: String,
}

impl MqttTarget {
    /// Parses `mqtt://host[:port][/topic-prefix]`.
    ///
    /// # Errors
    /// [`MonitorError::MqttUrl`] naming what is wrong.
    pub fn parse(url: &str) -> Result<MqttTarget> {
        let bad = |got: String| {
            Error::Monitor(MonitorError::MqttUrl {
                url: url.to_string(),
                expected: "mqtt://host[:port]/topic-prefix".into(),
                got,
            })
        };
        let rest = url.strip_prefix("mqtt://").ok_or_else(|| {
            bad(format!(
                "scheme `{}`",
                url.split("://").next().unwrap_or("")
            ))
        })?;
        let (hostport, prefix) = rest.split_once('/').unwrap_or((rest, ""));
        let (host, port) = match hostport.rsplit_once(':') {
            Some((h, p)) => (
                h,
                p.parse::<u16>()
                    .map_err(|_| bad(format!("port `{p}` (expected 1–65535)")))?,
            ),
            None => (hostport, DEFAULT_PORT),
        };
        if host.is_empty() {
            return Err(bad("no host".into()));
        }
        if port == 0 {
            return Err(bad("port 0 (expected 1–65535)".into()));
        }
        let prefix = prefix.trim_end_matches('/');
        if prefix.contains(['+', '#']) {
            return Err(bad(format!(
                "topic prefix `{prefix}` with a wildcard (`+` or `#`)"
            )));
        }
        Ok(MqttTarget {
            host: host.to_string(),
            port,
            prefix: if prefix.is_empty() {
                "axlediag".into()
            } else {
                prefix.to_string()
            },
        })
    }
}

/// One message waiting for the broker.
#[derive(Debug, Clone)]
struct Message {
    topic: String,
    payload: Vec<u8>,
}

#[derive(Debug, Default)]
struct Outbox {
    queue: VecDeque<Message>,
    /// Dropped because the outbox was full.
    dropped: usize,
    /// Acknowledged by the broker.
    delivered: usize,
    /// No more messages are coming: deliver what is left and end, by this time at the latest.
    closing: Option<Instant>,
}

/// What happened to the messages of a publisher, when it finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MqttSummary {
    /// Acknowledged by the broker.
    pub delivered: usize,
    /// Still waiting when the publisher gave up (the broker was unreachable).
    pub undelivered: usize,
    /// Dropped from a full outbox.
    pub dropped: usize,
}

/// A publisher of one bench's results.
pub struct Publisher {
    outbox: Arc<(Mutex<Outbox>, Condvar)>,
    thread: Option<JoinHandle<()>>,
    topic: String,
    bench: String,
}

impl std::fmt::Debug for Publisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Publisher")
            .field("topic", &self.topic)
            .finish()
    }
}

/// Reports of the delivery thread (the broker went away, came back, messages dropped).
pub type Notice = Box<dyn Fn(&str) + Send>;

impl Publisher {
    /// Starts publishing `bench`'s results to `target`. Does not wait for the broker: an
    /// unreachable broker is reported through `notice` (once) and retried.
    pub fn start(target: &MqttTarget, bench: &str, notice: Notice) -> Publisher {
        let id = format!("axlediag-{bench}-{}", std::process::id());
        let mut o = MqttOptions::new(id, target.host.clone(), target.port);
        o.set_keep_alive(Duration::from_secs(30));
        // Our outbox, not the session, keeps what is unacknowledged (module docs).
        o.set_clean_session(true);
        o.set_max_packet_size(1 << 20, 1 << 20);
        let (client, conn) = Client::new(o, 64);
        let outbox: Arc<(Mutex<Outbox>, Condvar)> = Arc::default();
        let thread = {
            let outbox = Arc::clone(&outbox);
            let broker = format!("{}:{}", target.host, target.port);
            std::thread::spawn(move || deliver(client, conn, &outbox, &broker, notice))
        };
        Publisher {
            outbox,
            thread: Some(thread),
            topic: format!("{}/{}", target.prefix, bench),
            bench: bench.to_string(),
        }
    }

    fn push(&self, topic: String, payload: serde_json::Value) {
        let (m, cv) = &*self.outbox;
        let Ok(mut o) = m.lock() else { return };
        if o.queue.len() >= OUTBOX_MESSAGES {
            o.dropped += 1;
        } else {
            o.queue.push_back(Message {
                topic,
                payload: payload.to_string().into_bytes(),
            });
        }
        cv.notify_all();
    }

    /// Queues the messages of one stored recording: the recording, then each of its alarms.
    #[allow(clippy::too_many_arguments)]
    pub fn recording(
        &self,
        path: &std::path::Path,
        serial: &str,
        status: &FileStatus,
        point: Option<&OperatingPoint>,
        diagnosis: Option<&DiagnosisRow>,
        meshing_cycles_total: Option<f64>,
        alarms: &[Alarm],
    ) {
        let (status_text, error) = match status {
            FileStatus::Ok => ("ok", None),
            FileStatus::Failed(why) => ("failed", Some(why.as_str())),
        };
        let alarm_list: Vec<serde_json::Value> = alarms.iter().map(alarm_json).collect();
        let file = path.display().to_string();
        self.push(
            format!("{}/recording", self.topic),
            json!({
                "bench": self.bench,
                "axle": serial,
                "path": file,
                "status": status_text,
                "error": error,
                "operating_point": point.map(|p| json!({
                    "speed_rpm": p.speed_rpm,
                    "regime": p.regime,
                    "torque_nm": p.torque_nm,
                    "label": p.label(),
                })),
                "verdict": diagnosis.map(|d| json!({
                    "class": d.class,
                    "backlash_mm": d.backlash_mm,
                    "backlash_low_mm": d.backlash_low_mm,
                    "backlash_high_mm": d.backlash_high_mm,
                    "confidence": d.confidence,
                    "resolvable": d.resolvable,
                    "label": d.label(),
                })),
                "meshing_cycles_total": meshing_cycles_total,
                "alarms": alarm_list,
            }),
        );
        for a in alarms {
            let mut m = alarm_json(a);
            m["bench"] = json!(self.bench);
            m["axle"] = json!(serial);
            m["path"] = json!(file);
            self.push(format!("{}/alarm", self.topic), m);
        }
    }

    /// Delivers what is queued, waiting up to `wait` for the broker, then disconnects.
    pub fn finish(mut self, wait: Duration) -> MqttSummary {
        let (m, cv) = &*self.outbox;
        if let Ok(mut o) = m.lock() {
            o.closing = Some(Instant::now() + wait);
            cv.notify_all();
        }
        if let Some(t) = self.thread.take() {
            // The delivery thread ends by the deadline; a panic of it leaves only the counts.
            t.join().ok();
        }
        m.lock().map_or(
            MqttSummary {
                delivered: 0,
                undelivered: 0,
                dropped: 0,
            },
            |o| MqttSummary {
                delivered: o.delivered,
                undelivered: o.queue.len(),
                dropped: o.dropped,
            },
        )
    }
}

fn alarm_json(a: &Alarm) -> serde_json::Value {
    json!({
        "kind": a.kind.as_str(),
        "channel": a.channel,
        "indicator": a.indicator,
        "value": a.value,
        "limit": a.limit,
        "detail": a.detail,
        "items": a.items.iter().map(|i| json!({
            "channel": i.channel,
            "indicator": i.indicator,
            "order_re_pinion": i.order,
            "family": i.family,
            "value": i.value,
            "limit": i.limit,
        })).collect::<Vec<_>>(),
    })
}

/// The delivery thread: one message in flight, removed from the outbox when acknowledged,
/// sent again after a reconnect when it was not.
fn deliver(
    client: Client,
    mut conn: Connection,
    outbox: &(Mutex<Outbox>, Condvar),
    broker: &str,
    notice: Notice,
) {
    // The connection's writes happen on this thread (rumqttc's sync client).
    let _no_sigpipe = crate::monitor::net::NoSigpipe::new();
    let (m, cv) = outbox;
    let mut connected = false;
    let mut in_flight = false;
    let mut said_down = false;
    let mut said_dropped = 0;
    let mut disconnecting = false;
    loop {
        // Connecting gets the connect timeout; connected, the loop comes back soon to send.
        let wait = if connected {
            Duration::from_millis(20)
        } else {
            Duration::from_secs(5)
        };
        match conn.recv_timeout(wait) {
            Ok(Ok(Event::Incoming(Packet::ConnAck(_)))) => {
                connected = true;
                in_flight = false;
                if said_down {
                    notice(&format!(
                        "MQTT broker {broker} reachable again: sending what waited"
                    ));
                    said_down = false;
                }
            }
            Ok(Ok(Event::Incoming(Packet::PubAck(_)))) => {
                if in_flight && let Ok(mut o) = m.lock() {
                    o.queue.pop_front();
                    o.delivered += 1;
                    cv.notify_all();
                }
                in_flight = false;
            }
            Ok(Ok(Event::Outgoing(rumqttc::Outgoing::Disconnect))) => return,
            Ok(Ok(_)) | Err(RecvTimeoutError::Timeout) => {}
            Ok(Err(_)) if disconnecting => return,
            Ok(Err(e)) => {
                connected = false;
                in_flight = false;
                if !said_down {
                    notice(&format!(
                        "MQTT broker {broker} unreachable ({e}): monitoring goes on, results wait and are sent when it is back"
                    ));
                    said_down = true;
                }
                let closing = m.lock().map_or(Some(Instant::now()), |o| o.closing);
                match closing {
                    Some(by) if Instant::now() >= by => return,
                    Some(_) => std::thread::sleep(Duration::from_millis(200)),
                    None => std::thread::sleep(Duration::from_millis(500)),
                }
            }
            Err(RecvTimeoutError::Disconnected) => return,
        }
        let Ok(o) = m.lock() else { return };
        if o.dropped > said_dropped {
            notice(&format!(
                "MQTT outbox full ({OUTBOX_MESSAGES} messages): {} message(s) dropped",
                o.dropped
            ));
            said_dropped = o.dropped;
        }
        let done = o
            .closing
            .is_some_and(|by| o.queue.is_empty() || Instant::now() >= by);
        if done && !disconnecting {
            drop(o);
            // Once: the loop ends when the disconnect has gone out (or the connection has).
            disconnecting = true;
            if !connected || client.try_disconnect().is_err() {
                return;
            }
        } else if connected && !in_flight && !disconnecting {
            if let Some(msg) = o.queue.front() {
                let (topic, payload) = (msg.topic.clone(), msg.payload.clone());
                drop(o);
                in_flight = client
                    .try_publish(topic, QoS::AtLeastOnce, false, payload)
                    .is_ok();
            }
        }
    }
}
