"""The bundled example worlds, event streams and activity models, installed as the data
package ``kb_expect.worlds_files``; :mod:`kb_expect.io.bundled` finds them by name."""
