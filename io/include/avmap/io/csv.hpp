// CSV text fields as RFC 4180 writes them, made safe to open in a
// spreadsheet, and the rows avmap reads back (its sweep files).
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace avmap::io {

// One text field of a CSV row. A field that starts with '=', '+', '-', '@',
// a tab or a carriage return (which spreadsheets take for a formula) gets a
// leading apostrophe (OWASP's advice); a field holding ',', '"', '\n' or '\r'
// is quoted, its quotes doubled (RFC 4180). Other fields are written as they
// are. Numbers are not text fields: write them directly.
std::string csv_field(std::string_view text);

// The fields of one CSV line (RFC 4180: quoted fields, "" inside them; the
// line holds no line break). Throws avmap::Error naming `where` on an
// unterminated quote or text after a closing quote.
std::vector<std::string> split_csv_line(std::string_view line, std::string_view where);

}  // namespace avmap::io
