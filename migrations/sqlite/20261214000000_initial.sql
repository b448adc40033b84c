-- The first schema of a teaching service: sessions, their episodes, the
-- steps of each episode, the state table (prototype scans and Q-values) as of
-- the last ended episode, and every utterance of the teacher.
--
-- Readings are BLOBs of little-endian f32, four bytes a value. Times are
-- RFC 3339 text supplied by the caller. Booleans are 0 or 1.

CREATE TABLE sessions (
    id TEXT PRIMARY KEY NOT NULL,
    token_sha256 TEXT NOT NULL,
    world TEXT NOT NULL,
    language TEXT NOT NULL,
    -- Learner and episode parameters, opaque JSON text owned by the service.
    params_json TEXT NOT NULL,
    n_beams INTEGER NOT NULL CHECK (n_beams > 0),
    created_at TEXT NOT NULL
);

-- Sessions are listed oldest first.
CREATE INDEX sessions_by_created_at ON sessions (created_at, id);

CREATE TABLE episodes (
    session_id TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    -- 1-based per session.
    number INTEGER NOT NULL CHECK (number >= 1),
    mode TEXT NOT NULL,
    speed REAL NOT NULL,
    max_steps INTEGER NOT NULL,
    started_at TEXT NOT NULL,
    status TEXT NOT NULL DEFAULT 'running'
        CHECK (status IN ('running', 'ended', 'interrupted')),
    -- The summary: NULL until the episode ends, all set once it has.
    steps INTEGER,
    total_reward REAL,
    user_reward REAL,
    reached_goal INTEGER CHECK (reached_goal IN (0, 1)),
    collided INTEGER CHECK (collided IN (0, 1)),
    end_reason TEXT,
    sim_seconds REAL,
    path_length_m REAL,
    feedback_events INTEGER,
    states_created INTEGER,
    ended_at TEXT,
    PRIMARY KEY (session_id, number),
    CHECK (
        status <> 'ended' OR (
            steps IS NOT NULL AND total_reward IS NOT NULL
            AND user_reward IS NOT NULL AND reached_goal IS NOT NULL
            AND collided IS NOT NULL AND end_reason IS NOT NULL
            AND sim_seconds IS NOT NULL AND path_length_m IS NOT NULL
            AND feedback_events IS NOT NULL AND states_created IS NOT NULL
            AND ended_at IS NOT NULL
        )
    )
);

-- At start-up the service marks the episodes a crash left running; few rows
-- are ever running, so a partial index finds them without a scan.
CREATE INDEX episodes_running ON episodes (session_id, number) WHERE status = 'running';

-- Clustered on its key: steps are written and read back in key order.
CREATE TABLE steps (
    session_id TEXT NOT NULL,
    episode_number INTEGER NOT NULL,
    step_idx INTEGER NOT NULL CHECK (step_idx >= 0),
    x_m REAL NOT NULL,
    y_m REAL NOT NULL,
    heading_rad REAL NOT NULL,
    -- No foreign key to states: the state table is written only when an
    -- episode ends and may shrink, while its steps are written as they happen.
    state_id INTEGER,
    state_is_new INTEGER NOT NULL CHECK (state_is_new IN (0, 1)),
    first_action TEXT,
    first_weight REAL,
    second_action TEXT,
    second_weight REAL,
    linear_m_s REAL NOT NULL,
    angular_rad_s REAL NOT NULL,
    reward REAL NOT NULL,
    user_reward REAL NOT NULL,
    PRIMARY KEY (session_id, episode_number, step_idx),
    FOREIGN KEY (session_id, episode_number)
        REFERENCES episodes (session_id, number) ON DELETE CASCADE
) WITHOUT ROWID;

-- A rowid table (not WITHOUT ROWID) because a row holds three scans, more
-- than a twentieth of a page.
CREATE TABLE states (
    session_id TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    -- 0-based, dense: the index of the state in the learner's table.
    state_id INTEGER NOT NULL CHECK (state_id >= 0),
    prototype BLOB NOT NULL CHECK (length(prototype) % 4 = 0),
    mean BLOB CHECK (length(mean) % 4 = 0),
    sq_dev BLOB CHECK (length(sq_dev) % 4 = 0),
    count INTEGER NOT NULL,
    q_forward REAL NOT NULL,
    q_backward REAL NOT NULL,
    q_left REAL NOT NULL,
    q_right REAL NOT NULL,
    -- No foreign key: a state may be built before any episode is stored.
    created_in_episode INTEGER NOT NULL,
    PRIMARY KEY (session_id, state_id)
);

CREATE TABLE utterances (
    id INTEGER PRIMARY KEY NOT NULL,
    session_id TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    -- Both NULL for words spoken between episodes. SQLite skips a composite
    -- foreign key whose columns hold a NULL.
    episode_number INTEGER,
    step_idx INTEGER,
    text TEXT NOT NULL,
    source TEXT NOT NULL CHECK (source IN ('rest', 'ws', 'speech')),
    kind TEXT NOT NULL,
    words_json TEXT NOT NULL,
    action TEXT,
    reward REAL,
    created_at TEXT NOT NULL,
    FOREIGN KEY (session_id, episode_number)
        REFERENCES episodes (session_id, number) ON DELETE CASCADE
);

-- A session's utterances, in the order they were stored.
CREATE INDEX utterances_by_session ON utterances (session_id, id);
