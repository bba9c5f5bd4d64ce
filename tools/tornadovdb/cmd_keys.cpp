// tornadovdb keys: every scene key with its default, range, unit, flag and doc.
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "commands.h"

namespace tornado::cli {

void addKeysCommand(CLI::App& root) {
    registerCommand(root, "keys",
                    "List every scene key with its default, type, range, unit, flag and doc (--markdown: the "
                    "reference docs/keys.md holds; --json: for tools)",
                    [](CLI::App& app) -> Runner {
                        struct Args {
                            bool markdown = false, json = false;
                            std::string prefix;
                        };
                        auto a = std::make_shared<Args>();
                        app.add_option("prefix", a->prefix, "only the keys starting with this (e.g. render, deck.)");
                        app.add_flag("--markdown", a->markdown, "the Markdown reference (docs/keys.md)");
                        app.add_flag("--json", a->json, "a JSON array of {key, type, default, range, unit, flag, doc}");
                        app.footer(helpFooter({"tornadovdb keys render.medium", "tornadovdb keys --markdown"}));
                        return [a]() {
                            if (a->markdown && a->json) throw UsageError("give --markdown or --json, not both");
                            if (a->markdown && !a->prefix.empty())
                                throw UsageError("--markdown writes the whole reference; drop '" + a->prefix + "'");
                            if (a->markdown) {
                                std::cout << sceneKeysMarkdown();
                                return 0;
                            }
                            nlohmann::json list = nlohmann::json::array();
                            size_t shown = 0;
                            for (const KeyDoc& k : sceneKeyDocs()) {
                                if (k.key.rfind(a->prefix, 0) != 0) continue;
                                ++shown;
                                if (a->json) {
                                    list.push_back({{"key", k.key}, {"type", k.type}, {"default", k.defaultValue},
                                                    {"range", k.range}, {"unit", keyUnit(k)}, {"flag", k.flag},
                                                    {"doc", k.doc}});
                                    continue;
                                }
                                std::string line = k.key + " = " + (k.defaultValue.is_null() ? "null" : k.defaultValue.dump());
                                const std::string unit = keyUnit(k);
                                if (!unit.empty()) line += " " + unit;
                                if (!k.range.empty()) line += "  " + k.range;
                                if (!k.flag.empty()) line += "  (" + k.flag + ")";
                                std::cout << line << "\n    " << k.doc << "\n";
                            }
                            if (a->json) std::cout << list.dump(2) << "\n";
                            if (shown == 0)
                                throw UsageError("no scene key starts with '" + a->prefix +
                                                 "'; the sections are: " + [] {
                                                     std::string s;
                                                     for (const std::string& k : sceneSectionKeys())
                                                         s += (s.empty() ? "" : ", ") + k;
                                                     return s;
                                                 }());
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
