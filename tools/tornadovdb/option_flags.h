#pragma once
/// \file option_flags.h
/// Command-line flags from option tables (core/option_table.h): every entry with a flag becomes a
/// CLI11 option whose help is the entry's doc with its range or names and its default, and whose
/// value is parsed by the entry (a bad value names the flag and what was expected). Ranges are
/// checked by the options' validate(), with every other problem at once.

#include <CLI/CLI.hpp>

#include "tornado/core/error.h"
#include "tornado/core/option_table.h"
#include "tornado/fields/volume_layer.h"

namespace tornado::cli {

/// Adds the flags of `table` (nested sections included) acting on `options`, which must outlive
/// the parse. Bool entries are switches (`--png` sets true).
template <class T>
void addTableFlags(CLI::App& app, const OptionTable<T>& table, T& options) {
    for (const auto& e : table.flagEntries()) {
        std::string help = e.doc;
        if (e.range.bounded()) help += ", in " + e.range.text();
        if (e.isFlagOnly) {
            app.add_flag_callback(
                e.flag, [&options, parse = e.parse] { parse(options, "true"); }, help);
            continue;
        }
        app.add_option_function<std::string>(
               e.flag,
               [&options, parse = e.parse, flag = e.flag](const std::string& v) {
                   try {
                       parse(options, v);
                   } catch (const UsageError& ex) {
                       throw CLI::ValidationError(flag, ex.what());
                   }
               },
               help)
            ->type_name(e.type)
            ->default_str(e.show(options));
    }
}

/// Every volume layer's flags: --no-<layer>, then its table's (--deck-density, ...).
inline void addLayerFlags(CLI::App& app, LayerSettings& layers) {
    for (const VolumeLayer* l : volumeLayers()) {
        app.add_flag_callback(
            "--no-" + l->name(), [&layers, l] { l->setEnabled(layers, false); },
            "no " + l->what() + " (no " + l->filePattern() + ")");
        addTableFlags(app, l->table(), layers);
    }
}

}  // namespace tornado::cli
