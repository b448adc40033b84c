//! Turns the teacher's words into teaching events (filled in by the interpreter work).
