//! Session stores: a robot's planning stream and simulator episodes live here between requests.
//! Each store has a capacity and an idle timeout; expired sessions are swept on every insert and
//! by the server's periodic sweeper.

use super::ServiceError;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

struct Entry<T> {
    value: Arc<Mutex<T>>,
    last_used: Instant,
}

/// Sessions of one kind.
pub struct SessionStore<T> {
    kind: &'static str,
    max: usize,
    idle: Duration,
    map: Mutex<HashMap<String, Entry<T>>>,
}

/// Locks a session value, recovering from a poisoned lock (a panic inside a request must not
/// take the session down with a second panic).
pub fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl<T> SessionStore<T> {
    /// An empty store for `max` sessions that expire after `idle` without use.
    pub fn new(kind: &'static str, max: usize, idle: Duration) -> SessionStore<T> {
        SessionStore {
            kind,
            max,
            idle,
            map: Mutex::new(HashMap::new()),
        }
    }

    /// Adds a session and returns its id; `Overloaded` when the store is full.
    pub fn insert(&self, value: T) -> Result<String, ServiceError> {
        let mut map = lock(&self.map);
        let now = Instant::now();
        map.retain(|_, e| now.duration_since(e.last_used) < self.idle);
        if map.len() >= self.max {
            return Err(ServiceError::Overloaded(format!(
                "{} {} sessions are open, the server's limit; close one or wait for idle ones to expire",
                map.len(),
                self.kind
            )));
        }
        let id = format!("{:032x}", rand::random::<u128>());
        map.insert(
            id.clone(),
            Entry {
                value: Arc::new(Mutex::new(value)),
                last_used: now,
            },
        );
        Ok(id)
    }

    /// The session `id` (marked used now).
    pub fn get(&self, id: &str) -> Result<Arc<Mutex<T>>, ServiceError> {
        let mut map = lock(&self.map);
        let now = Instant::now();
        match map.get_mut(id) {
            Some(e) if now.duration_since(e.last_used) < self.idle => {
                e.last_used = now;
                Ok(e.value.clone())
            }
            Some(_) => {
                map.remove(id);
                Err(ServiceError::NoSession(id.to_string()))
            }
            None => Err(ServiceError::NoSession(id.to_string())),
        }
    }

    /// Removes a session; whether it existed.
    pub fn remove(&self, id: &str) -> bool {
        lock(&self.map).remove(id).is_some()
    }

    /// Drops expired sessions; returns how many.
    pub fn sweep(&self) -> usize {
        let mut map = lock(&self.map);
        let now = Instant::now();
        let before = map.len();
        map.retain(|_, e| now.duration_since(e.last_used) < self.idle);
        before - map.len()
    }

    /// Open sessions.
    pub fn len(&self) -> usize {
        lock(&self.map).len()
    }

    /// Whether no session is open.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capacity_and_expiry() {
        let s: SessionStore<u32> = SessionStore::new("test", 2, Duration::from_millis(50));
        let a = s.insert(1).unwrap();
        let _b = s.insert(2).unwrap();
        assert!(matches!(s.insert(3), Err(ServiceError::Overloaded(_))));
        assert_eq!(*lock(&s.get(&a).unwrap()), 1);
        assert!(s.remove(&a));
        assert!(matches!(s.get(&a), Err(ServiceError::NoSession(_))));
        std::thread::sleep(Duration::from_millis(60));
        assert_eq!(s.sweep(), 1);
        assert!(s.is_empty());
    }
}
