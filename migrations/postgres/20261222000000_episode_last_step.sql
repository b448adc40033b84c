-- When an episode's latest steps committed. An episode a crash interrupted
-- never writes its end; at the next start its summary is made from its
-- committed steps, and this is when it stopped.
ALTER TABLE episodes ADD COLUMN last_step_at TEXT;
