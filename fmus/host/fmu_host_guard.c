/*
 * Loaded into the process's global scope before pythonfmu's library, so that its
 * call to finalizePythonInterpreter binds here and does nothing.
 *
 * pythonfmu runs finalizePythonInterpreter from a library destructor, after the C++
 * static destructors of the same library have already destroyed the shared pointer
 * it assigns to: a use after free that corrupts the heap whenever the library is
 * unloaded or the process exits (glibc then aborts, "corrupted double-linked list").
 * The interpreter it would finalize belongs to the host anyway.
 */
void finalizePythonInterpreter(void) {}
