//! The per-step trace of `chrono rollout`: one row per agent per step (and the reset state of
//! agents and landmarks), `episode,step,entity,x,y,vx,vy,ax,ay,reward`, floats in their
//! shortest exact form, written by an [`Observer`] of the rollout loop.
use std::io::Write;

use chrono_env::{Env, Flow, Observer, Transition};

/// The trace's header.
pub(crate) const HEADER: &str = "episode,step,entity,x,y,vx,vy,ax,ay,reward";

/// Writes the trace rows `episode,step,entity,x,y,vx,vy,ax,ay,reward`.
pub struct Trace<W: Write> {
    out: W,
    episode: usize,
    err: Option<std::io::Error>,
}

impl<W: Write> Trace<W> {
    /// A trace written to `out`, its header first.
    pub fn new(out: W) -> Self {
        let mut t = Trace { out, episode: 0, err: None };
        t.row(format_args!("{HEADER}\n"));
        t
    }

    /// The first write error, if any (the rows after it were not written).
    pub fn take_error(&mut self) -> Option<std::io::Error> {
        self.err.take()
    }

    /// Whether a write failed.
    pub fn failed(&self) -> bool {
        self.err.is_some()
    }

    fn row(&mut self, r: std::fmt::Arguments<'_>) {
        if self.err.is_none() {
            if let Err(e) = self.out.write_fmt(r) {
                self.err = Some(e);
            }
        }
    }
}

// `{:?}` prints the shortest decimal that parses back to the same f64.
impl<W: Write, P> Observer<P> for Trace<W> {
    fn on_reset(&mut self, env: &Env) {
        let (s, e) = (env.state(), self.episode);
        for i in 0..s.n {
            self.row(format_args!("{e},0,agent{i},{:?},{:?},{:?},{:?},,,\n", s.px[i], s.py[i], s.vx[i], s.vy[i]));
        }
        for k in 0..s.n {
            self.row(format_args!("{e},0,landmark{k},{:?},{:?},,,,,\n", s.lx[k], s.ly[k]));
        }
    }
    fn on_step(&mut self, t: &Transition<'_>, _: &mut P) -> Flow {
        let (s, e) = (t.state, self.episode);
        for i in 0..s.n {
            self.row(format_args!(
                "{e},{},agent{i},{:?},{:?},{:?},{:?},{:?},{:?},{:?}\n",
                t.step,
                s.px[i],
                s.py[i],
                s.vx[i],
                s.vy[i],
                t.actions[2 * i],
                t.actions[2 * i + 1],
                t.rewards[i]
            ));
        }
        if t.done {
            self.episode += 1;
        }
        Flow::Continue
    }
}
