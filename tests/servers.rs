//! Private PostgreSQL and Mosquitto servers for the plant tests and benches: each in a temp
//! dir, on a free loopback port, stopped when dropped. PostgreSQL refuses to run as root, so
//! as root the server runs as `nobody` (setpriv). A missing server binary gives `None` and
//! the reason, printed, so a test can say why it was skipped; `.ci/run` installs both.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A free loopback port (bound and released: another process could take it in between, which
/// the server's start then reports).
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// The directory holding `initdb`, `pg_ctl` and `postgres`: on PATH, or Debian's
/// /usr/lib/postgresql/<version>/bin (newest first).
fn pg_bin_dir() -> Option<PathBuf> {
    let on_path = std::env::var_os("PATH").and_then(|p| {
        std::env::split_paths(&p).find(|d| d.join("initdb").is_file() && d.join("pg_ctl").is_file())
    });
    on_path.or_else(|| {
        let mut dirs: Vec<PathBuf> = std::fs::read_dir("/usr/lib/postgresql")
            .ok()?
            .filter_map(|e| e.ok().map(|e| e.path().join("bin")))
            .filter(|d| d.join("initdb").is_file())
            .collect();
        dirs.sort();
        dirs.pop()
    })
}

/// A private PostgreSQL server.
pub struct PgServer {
    bin: PathBuf,
    data: PathBuf,
    port: u16,
    fsync: bool,
    _dir: tempfile::TempDir,
}

impl PgServer {
    /// Starts a server with `fsync` off (tests: durability is not what they check), or
    /// `None` with the reason printed.
    pub fn start() -> Option<PgServer> {
        PgServer::start_with(false)
    }

    /// Starts a server; `fsync` on for a measurement of what a plant's server does.
    pub fn start_with(fsync: bool) -> Option<PgServer> {
        let Some(bin) = pg_bin_dir() else {
            println!(
                "skipped: no PostgreSQL server (initdb, pg_ctl) on PATH or in /usr/lib/postgresql"
            );
            return None;
        };
        let dir = tempfile::tempdir().expect("tempdir");
        let data = dir.path().join("data");
        if is_root() {
            let st = Command::new("chown")
                .args(["65534:65534"])
                .arg(dir.path())
                .status();
            if !st.is_ok_and(|s| s.success()) {
                println!(
                    "skipped: cannot hand a data folder to nobody (chown) to run PostgreSQL as"
                );
                return None;
            }
        }
        let s = PgServer {
            bin,
            data,
            port: free_port(),
            fsync,
            _dir: dir,
        };
        let out = s
            .command("initdb")
            .arg("-D")
            .arg(&s.data)
            .args([
                "-U",
                "axlediag",
                "--auth=trust",
                "--locale=C",
                "-E",
                "UTF8",
                "--no-sync",
            ])
            .output();
        match out {
            Ok(o) if o.status.success() => {}
            Ok(o) => {
                println!(
                    "skipped: initdb failed: {}",
                    String::from_utf8_lossy(&o.stderr).trim()
                );
                return None;
            }
            Err(e) => {
                println!("skipped: cannot run initdb: {e}");
                return None;
            }
        }
        if let Err(e) = s.pg_ctl_start() {
            println!("skipped: the PostgreSQL server did not start: {e}");
            return None;
        }
        Some(s)
    }

    /// A command of the server's, as its user.
    fn command(&self, name: &str) -> Command {
        let exe = self.bin.join(name);
        if is_root() {
            let mut c = Command::new("setpriv");
            c.args(["--reuid=65534", "--regid=65534", "--clear-groups"])
                .arg(exe);
            c
        } else {
            Command::new(exe)
        }
    }

    fn pg_ctl_start(&self) -> Result<(), String> {
        let opts = format!(
            "-p {} -c listen_addresses=127.0.0.1 -k {} -c fsync={} -c max_connections=50",
            self.port,
            self.data.display(),
            if self.fsync { "on" } else { "off" }
        );
        let o = self
            .command("pg_ctl")
            .arg("-D")
            .arg(&self.data)
            .arg("-l")
            .arg(self.data.join("server.log"))
            .args(["-o", &opts, "-w", "-t", "30", "start"])
            .stdout(Stdio::null())
            .output()
            .map_err(|e| e.to_string())?;
        if o.status.success() {
            Ok(())
        } else {
            Err(format!(
                "{}; log: {}",
                String::from_utf8_lossy(&o.stderr).trim(),
                std::fs::read_to_string(self.data.join("server.log")).unwrap_or_default()
            ))
        }
    }

    /// Stops the server (`fast`: clients are disconnected, as at a server restart).
    pub fn stop(&self) {
        let _ = self
            .command("pg_ctl")
            .arg("-D")
            .arg(&self.data)
            .args(["-m", "fast", "-w", "stop"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status();
    }

    /// Starts the stopped server again on its port.
    pub fn restart(&self) {
        self.pg_ctl_start().expect("server starts again");
    }

    /// A new empty database `name`, and its URL.
    pub fn database(&self, name: &str) -> String {
        let mut c = postgres::Client::connect(&self.url("postgres"), postgres::NoTls)
            .expect("connect to the test server");
        c.batch_execute(&format!("CREATE DATABASE {name}"))
            .expect("create database");
        self.url(name)
    }

    /// The URL of database `name`.
    pub fn url(&self, name: &str) -> String {
        format!("postgres://axlediag@127.0.0.1:{}/{name}", self.port)
    }
}

impl Drop for PgServer {
    fn drop(&mut self) {
        let _ = self
            .command("pg_ctl")
            .arg("-D")
            .arg(&self.data)
            .args(["-m", "immediate", "-w", "stop"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status();
    }
}

/// A private Mosquitto broker.
pub struct MqttBroker {
    child: Option<Child>,
    port: u16,
    conf: PathBuf,
    _dir: tempfile::TempDir,
}

fn mosquitto_bin() -> Option<PathBuf> {
    let on_path = std::env::var_os("PATH").and_then(|p| {
        std::env::split_paths(&p)
            .map(|d| d.join("mosquitto"))
            .find(|f| f.is_file())
    });
    on_path.or_else(|| {
        let f = Path::new("/usr/sbin/mosquitto");
        f.is_file().then(|| f.to_path_buf())
    })
}

impl MqttBroker {
    /// Starts a broker on a free loopback port, or `None` with the reason printed.
    pub fn start() -> Option<MqttBroker> {
        MqttBroker::start_on(free_port())
    }

    /// Starts a broker on `port`.
    pub fn start_on(port: u16) -> Option<MqttBroker> {
        let dir = tempfile::tempdir().expect("tempdir");
        let conf = dir.path().join("mosquitto.conf");
        // Started as root, mosquitto drops to its own user, which must write the persistence
        // file into this folder.
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o777))
            .expect("broker folder permissions");
        std::fs::write(
            &conf,
            // Persistence (saved at a clean stop): a subscriber's session and what is queued
            // for it outlive a restart, so a test can stop the broker and start it again.
            format!(
                "listener {port} 127.0.0.1\nallow_anonymous true\npersistence true\npersistence_location {}/\n",
                dir.path().display()
            ),
        )
        .expect("broker config");
        let mut b = MqttBroker {
            child: None,
            port,
            conf,
            _dir: dir,
        };
        if mosquitto_bin().is_none() {
            println!("skipped: no MQTT broker (mosquitto) on PATH or in /usr/sbin");
            return None;
        }
        if let Err(e) = b.run() {
            println!("skipped: mosquitto did not start: {e}");
            return None;
        }
        Some(b)
    }

    fn run(&mut self) -> Result<(), String> {
        let bin = mosquitto_bin().ok_or("no mosquitto")?;
        let child = Command::new(bin)
            .arg("-c")
            .arg(&self.conf)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| e.to_string())?;
        self.child = Some(child);
        let start = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", self.port)).is_err() {
            if start.elapsed() > Duration::from_secs(10) {
                return Err(format!("not listening on port {} after 10 s", self.port));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(())
    }

    /// The broker's port.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Stops the broker cleanly (SIGTERM: it saves its sessions) and waits for it.
    pub fn stop(&mut self) {
        if let Some(mut c) = self.child.take() {
            // SAFETY: kill(2) on our own child's pid, with a valid signal.
            unsafe {
                libc::kill(c.id() as libc::pid_t, libc::SIGTERM);
            }
            c.wait().expect("broker ends");
        }
    }

    /// Starts the stopped broker again on its port.
    pub fn restart(&mut self) {
        self.run().expect("broker starts again");
    }
}

impl Drop for MqttBroker {
    fn drop(&mut self) {
        self.stop();
    }
}
