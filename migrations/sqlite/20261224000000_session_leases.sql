-- Which instance runs each session (several instances on one database).
--
-- A session is run by at most one instance at a time: the one whose lease
-- has not expired. An instance takes a session's lease when it loads the
-- session, renews every lease it holds every two seconds, and gives it up
-- (expires_at_ms = 0) when the session leaves its memory. Another instance
-- takes over a lease only once it has expired, and every taking increments
-- the epoch: the fencing token. Every write of a session's rows checks,
-- in its own transaction, that the lease still has the epoch the writer
-- took it with, so an instance that lost its lease can no longer write.
--
-- Times are milliseconds since the Unix epoch on the instances' clocks,
-- which must agree within a fraction of the lease time (6 s); fencing keeps
-- the rows consistent whatever the clocks say.
CREATE TABLE session_leases (
    session_id TEXT PRIMARY KEY NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    -- The instance's advertised URL (--advertise-url): unique per instance.
    owner TEXT NOT NULL,
    epoch INTEGER NOT NULL CHECK (epoch >= 1),
    -- Another instance that received requests for the session (nginx sends
    -- them there by the hash of its id): the holder hands the session over
    -- once it is idle, so it runs where its requests arrive.
    wanted_by TEXT,
    expires_at_ms INTEGER NOT NULL
);

-- Every lease ever granted, for audits: one owner per epoch of a session.
CREATE TABLE session_lease_grants (
    session_id TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    epoch INTEGER NOT NULL,
    owner TEXT NOT NULL,
    granted_at TEXT NOT NULL,
    PRIMARY KEY (session_id, epoch)
);

-- The lease epoch the episode was run under; NULL for episodes run before
-- leases existed.
ALTER TABLE episodes ADD COLUMN lease_epoch INTEGER;
